//! Validation during training: the Chamfer distance of the deformed templates to held-out
//! targets beside that of the undeformed templates, overall and per category.

use std::sync::Arc;

use burn::prelude::*;
use serde::{Deserialize, Serialize};

use crate::Result;
use crate::data::Category;
use crate::data::batch::{LoaderConfig, ShapeViewDataset, ShapeViewLoader};
use crate::model::DeformNet;
use crate::ops::BatchReduction;
use crate::ops::chamfer::{ChamferOptions, chamfer_distance};
use crate::ops::ffd::ffd_displace_grid;
use crate::ops::host::read_vec;

/// Mean Chamfer of the output and of the undeformed template for one category.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CategoryValidation {
    /// Serialized as the category's name.
    pub category: Category,
    /// Mean Chamfer of the deformed templates to the targets.
    pub chamfer: f64,
    /// Mean Chamfer of the undeformed templates to the targets.
    pub template_chamfer: f64,
    /// `chamfer / template_chamfer` (NaN when the template's is 0).
    pub ratio: f64,
    /// Items of the category validated.
    pub items: usize,
}

/// The figures of one validation pass (Chamfer as the training loss measures it: squared
/// distances, mean over each cloud's points, both directions summed).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Validation {
    /// Mean Chamfer of the deformed templates to the targets, over all items.
    pub chamfer: f64,
    /// Mean Chamfer of the undeformed templates to the targets, over all items.
    pub template_chamfer: f64,
    /// `chamfer / template_chamfer`: below 1 when the deformation helps.
    pub ratio: f64,
    /// Items validated.
    pub items: usize,
    /// The same per category, for the categories with items.
    pub per_category: Vec<CategoryValidation>,
}

/// Runs `model` (without autodiff) over the items of `data` for epoch 0 (the dataset's fixed
/// view and template draw of each target), in batches of `batch_size` on `device`.
///
/// # Errors
/// An item that cannot be loaded, or a model whose output does not fit the templates.
pub fn validate(
    model: &DeformNet,
    data: &Arc<ShapeViewDataset>,
    batch_size: usize,
    device: &Device,
) -> Result<Validation> {
    let config = LoaderConfig { batch_size, shuffle: false, seed: 0, drop_last: false, prefetch: 1 };
    let loader = ShapeViewLoader::new(Arc::clone(data), config)?;
    let per_item = ChamferOptions::default().with_batch_reduction(BatchReduction::None);
    let mut sums = [(0.0f64, 0.0f64, 0usize); 5];
    for batch in loader.epoch(0, device) {
        let batch = batch?;
        let categories: Vec<Category> = batch.targets.iter().map(|k| k.category).collect();
        let offsets = model.forward(batch.images, batch.template_voxels);
        let points = ffd_displace_grid(batch.template_points.clone(), batch.template_basis, offsets)?;
        let out = chamfer_distance(points, batch.target_points.clone(), &per_item)?.distance.reduced()?;
        let template = chamfer_distance(batch.template_points, batch.target_points, &per_item)?.distance.reduced()?;
        let out: Vec<f64> = read_vec("validate", out)?;
        let template: Vec<f64> = read_vec("validate", template)?;
        for ((c, o), t) in categories.iter().zip(out).zip(template) {
            let s = &mut sums[c.index()];
            s.0 += o;
            s.1 += t;
            s.2 += 1;
        }
    }
    let ratio = |a: f64, b: f64| if b > 0.0 { a / b } else { f64::NAN };
    let per_category: Vec<CategoryValidation> = Category::ALL
        .iter()
        .filter(|c| sums[c.index()].2 > 0)
        .map(|&c| {
            let (o, t, n) = sums[c.index()];
            let (o, t) = (o / n as f64, t / n as f64);
            CategoryValidation { category: c, chamfer: o, template_chamfer: t, ratio: ratio(o, t), items: n }
        })
        .collect();
    let items: usize = sums.iter().map(|s| s.2).sum();
    let n = items.max(1) as f64;
    let chamfer = sums.iter().map(|s| s.0).sum::<f64>() / n;
    let template_chamfer = sums.iter().map(|s| s.1).sum::<f64>() / n;
    Ok(Validation { chamfer, template_chamfer, ratio: ratio(chamfer, template_chamfer), items, per_category })
}
