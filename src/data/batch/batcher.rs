//! Items into tensor batches.

use burn::prelude::*;

use super::dataset::ShapeViewItem;
use crate::data::ShapeKey;
use crate::{Error, Result};

/// Turns items into a batch on a device. The same signature as burn 0.22's
/// `burn::data::dataloader::batcher::Batcher<I, O>`, which this crate cannot name: that
/// module only exists with burn's `dataset` feature, which is not enabled.
pub trait Batcher<I, O>: Send + Sync {
    /// The batch of `items`, its tensors on `device`.
    fn batch(&self, items: Vec<I>, device: &Device) -> O;
}

/// A batch of [`ShapeViewItem`]s as tensors.
#[derive(Debug, Clone)]
pub struct ShapeViewBatch {
    /// `[B, 3, H, W]` normalized input images.
    pub images: Tensor<4>,
    /// `[B, 1, R, R, R]` template occupancy 0/1.
    pub template_voxels: Tensor<5>,
    /// `[B, S, 3]` template surface samples.
    pub template_points: Tensor<3>,
    /// `[B, S, C]` Bernstein basis of the template points in the template's lattice.
    pub template_basis: Tensor<3>,
    /// `[B, M, 3]` ground-truth surface samples.
    pub target_points: Tensor<3>,
    /// `[B]` category index ([`crate::data::Category::index`]) of each target.
    pub categories: Tensor<1, Int>,
    /// The target shape of each item.
    pub targets: Vec<ShapeKey>,
    /// The template of each item.
    pub templates: Vec<ShapeKey>,
    /// View index of each image.
    pub views: Vec<usize>,
}

impl ShapeViewBatch {
    /// Number of items.
    pub fn len(&self) -> usize {
        self.targets.len()
    }

    /// Whether the batch has no item.
    pub fn is_empty(&self) -> bool {
        self.targets.is_empty()
    }

    /// Items `start..start + len` (all tensors and lists narrowed along the batch).
    ///
    /// # Errors
    /// A range past the batch's end, or an empty one.
    pub fn narrow(&self, start: usize, len: usize) -> Result<ShapeViewBatch> {
        if len == 0 || start + len > self.len() {
            return Err(Error::shape(
                "ShapeViewBatch::narrow",
                format!("items {start}..{} of a batch of {}", start + len, self.len()),
            ));
        }
        Ok(ShapeViewBatch {
            images: self.images.clone().narrow(0, start, len),
            template_voxels: self.template_voxels.clone().narrow(0, start, len),
            template_points: self.template_points.clone().narrow(0, start, len),
            template_basis: self.template_basis.clone().narrow(0, start, len),
            target_points: self.target_points.clone().narrow(0, start, len),
            categories: self.categories.clone().narrow(0, start, len),
            targets: self.targets[start..start + len].to_vec(),
            templates: self.templates[start..start + len].to_vec(),
            views: self.views[start..start + len].to_vec(),
        })
    }

    /// The same batch on `device`.
    pub fn to_device(self, device: &Device) -> ShapeViewBatch {
        ShapeViewBatch {
            images: self.images.to_device(device),
            template_voxels: self.template_voxels.to_device(device),
            template_points: self.template_points.to_device(device),
            template_basis: self.template_basis.to_device(device),
            target_points: self.target_points.to_device(device),
            categories: self.categories.to_device(device),
            ..self
        }
    }

    /// `parts` consecutive pieces of sizes differing by at most one (the first ones larger),
    /// for data-parallel steps.
    ///
    /// # Errors
    /// More parts than items, or none.
    pub fn split(&self, parts: usize) -> Result<Vec<ShapeViewBatch>> {
        let n = self.len();
        if parts == 0 || parts > n {
            return Err(Error::shape("ShapeViewBatch::split", format!("{parts} parts of a batch of {n} items")));
        }
        let mut start = 0;
        (0..parts)
            .map(|k| {
                let len = n / parts + usize::from(k < n % parts);
                let piece = self.narrow(start, len);
                start += len;
                piece
            })
            .collect()
    }
}

/// Stacks [`ShapeViewItem`]s; all items must agree on every size.
#[derive(Debug, Clone, Copy, Default)]
pub struct ShapeViewBatcher;

impl Batcher<ShapeViewItem, Result<ShapeViewBatch>> for ShapeViewBatcher {
    /// # Shapes
    /// - items: each with `image` `3 * H * H`, `template_voxels` `R^3`, `template_points`
    ///   `S * 3`, `template_basis` `S * C`, `target_points` `M * 3`, equal across items
    /// - returns the tensors documented on [`ShapeViewBatch`]
    fn batch(&self, items: Vec<ShapeViewItem>, device: &Device) -> Result<ShapeViewBatch> {
        const OP: &str = "ShapeViewBatcher::batch";
        let Some(first) = items.first() else {
            return Err(Error::shape(OP, "a batch needs at least one item"));
        };
        let b = items.len();
        let side = first.image_size as usize;
        let r = first.voxel_resolution;
        let c = first.control_points;
        let s = first.template_points.len() / 3;
        let m = first.target_points.len() / 3;
        for it in &items {
            let sizes = [
                ("image", it.image.len(), 3 * side * side),
                ("template_voxels", it.template_voxels.len(), r * r * r),
                ("template_points", it.template_points.len(), s * 3),
                ("template_basis", it.template_basis.len(), s * c),
                ("target_points", it.target_points.len(), m * 3),
            ];
            for (name, got, want) in sizes {
                if got != want || it.image_size as usize != side || it.voxel_resolution != r || it.control_points != c {
                    return Err(Error::shape(
                        OP,
                        format!(
                            "item {} (view {}) has {name} of {got} values, expected {want} like the first item \
                             (image {side}^2, voxels {r}^3, {s} template points, {c} control points, {m} target points)",
                            it.target, it.view
                        ),
                    ));
                }
            }
            if s == 0 || m == 0 {
                return Err(Error::shape(OP, format!("item {} has no template or target points", it.target)));
            }
        }

        let cat = |f: &dyn Fn(&ShapeViewItem) -> &[f32]| -> Vec<f32> {
            let mut v = Vec::with_capacity(b * f(first).len());
            for it in &items {
                v.extend_from_slice(f(it));
            }
            v
        };
        let images = Tensor::<4>::from_data(TensorData::new(cat(&|i| &i.image), [b, 3, side, side]), device);
        let template_voxels =
            Tensor::<5>::from_data(TensorData::new(cat(&|i| &i.template_voxels), [b, 1, r, r, r]), device);
        let template_points = Tensor::<3>::from_data(TensorData::new(cat(&|i| &i.template_points), [b, s, 3]), device);
        let template_basis = Tensor::<3>::from_data(TensorData::new(cat(&|i| &i.template_basis), [b, s, c]), device);
        let target_points = Tensor::<3>::from_data(TensorData::new(cat(&|i| &i.target_points), [b, m, 3]), device);
        let cats: Vec<i64> = items.iter().map(|i| i.target.category.index() as i64).collect();
        let categories = Tensor::<1, Int>::from_data(TensorData::new(cats, [b]), device);
        Ok(ShapeViewBatch {
            images,
            template_voxels,
            template_points,
            template_basis,
            target_points,
            categories,
            targets: items.iter().map(|i| i.target.clone()).collect(),
            templates: items.iter().map(|i| i.template.clone()).collect(),
            views: items.iter().map(|i| i.view).collect(),
        })
    }
}
