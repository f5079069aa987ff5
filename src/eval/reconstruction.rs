//! The paper's tables on any dataset: per category and mean, Chamfer, EMD and F-scores of
//! Ours (the model deforming a template retrieved by the image), Rtrv (that template undeformed)
//! and No Rtrv (a model trained with random templates, given a random same-category template)
//! for Table 1; the ablations of Table 2 and the EMD-trained model of Table 3 on the same
//! retrieved templates; and Ours on the templates' dense samples.

use std::sync::Arc;

use burn::prelude::*;
use rayon::prelude::*;

use super::dense::{DenseClouds, DenseJob, DenseRow, evaluate_dense, template_lattice};
use super::metrics::point_metrics;
use super::results::{ItemResult, Method, ResultRow, Table};
use super::tables::table_rows;
use crate::Result;
use crate::data::batch::{LoaderConfig, RandomSameCategory, ShapeViewDataset, ShapeViewLoader, TemplateSampler};
use crate::data::cache::ShapeCache;
use crate::data::{Category, ShapeKey};
use crate::geometry::{FfdLattice, Vec3, vec3s_from_flat};
use crate::model::DeformNet;
use crate::ops::ffd::ffd_displace_grid;
use crate::ops::host::read_vec;
use crate::progress::Progress;
use crate::retrieval::{Embedder, RetrievalIndex, RetrievalSampler};

/// What is evaluated.
pub struct EvalModels<'a> {
    /// The model under test (Ours), deforming retrieved templates.
    pub model: &'a DeformNet,
    /// The model trained with random templates (No Rtrv), if any.
    pub no_retrieval: Option<&'a DeformNet>,
    /// Other models on the same retrieved templates (the ablations), by name.
    pub variants: Vec<(String, &'a DeformNet)>,
    /// The model trained with the EMD loss (Table 3), on the same retrieved templates.
    pub emd_trained: Option<&'a DeformNet>,
    /// The image embedder that retrieves the templates.
    pub embedder: &'a Embedder,
    /// The retrieval index of the templates' shapes.
    pub index: &'a RetrievalIndex,
}

/// How the reconstruction evaluation runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvalOptions {
    /// Views per test shape: round `r` draws one view per shape with seed `seed + r`.
    pub rounds: usize,
    /// Images per forward pass.
    pub batch_size: usize,
    /// Base seed of the view rounds and the template draws.
    pub seed: u64,
    /// Images per category kept for the visual grid.
    pub grid_per_category: usize,
    /// Ours on the templates' dense samples against the truth's, for the first view round.
    pub dense: bool,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions { rounds: 5, batch_size: 16, seed: 0, grid_per_category: 2, dense: true }
    }
}

/// What [`evaluate_reconstruction`] measured.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalResults {
    /// Table rows: per category and mean, per table and method.
    pub rows: Vec<ResultRow>,
    /// Every image's metrics, per method.
    pub items: Vec<ItemResult>,
    /// Ours and Rtrv on the dense samples (empty unless [`EvalOptions::dense`]).
    pub dense: Vec<DenseRow>,
    /// The first images of each category (first view round), for the visual grid.
    pub grid: Vec<GridItem>,
}

/// One image of the visual grid: the input as a file, its camera, the three clouds, and what
/// deforms the template's dense samples and mesh the same way (its lattice and offsets).
#[derive(Debug, Clone, PartialEq)]
pub struct GridItem {
    /// The target's category.
    pub category: Category,
    /// The shape in the image.
    pub target: ShapeKey,
    /// The template deformed for it.
    pub template_key: ShapeKey,
    /// The input image's file.
    pub image: std::path::PathBuf,
    /// The view's index among the shape's renderings (the `view` of its [`ItemResult`]s).
    pub view_index: usize,
    /// The input's camera.
    pub view: crate::render::ViewParams,
    /// The template's points, undeformed.
    pub template: Vec<Vec3>,
    /// The model's output: the template's points deformed.
    pub output: Vec<Vec3>,
    /// The ground truth's points.
    pub truth: Vec<Vec3>,
    /// The template's FFD lattice.
    pub lattice: FfdLattice,
    /// Control-point displacements, `[l+1, m+1, n+1]` row-major.
    pub offsets: Vec<Vec3>,
    /// The template's dense samples, deformed, and the truth's (empty unless [`EvalOptions::dense`]).
    pub dense: Option<DenseClouds>,
}

fn grid_items(data: &ShapeViewDataset, predictions: &[Prediction], per_category: usize) -> Result<Vec<GridItem>> {
    let mut counts = [0usize; 5];
    let mut out = Vec::new();
    for p in predictions {
        let c = p.category.index();
        if counts[c] >= per_category {
            continue;
        }
        let Some(index) = data.keys().position(|k| *k == p.target) else { continue };
        let (Some(image), Some(view)) = (data.view_path(index, p.view), data.view_params(index, p.view)) else {
            continue;
        };
        counts[c] += 1;
        let lattice = template_lattice(data.cache(), &p.template)?;
        out.push(GridItem {
            category: p.category,
            target: p.target.clone(),
            template_key: p.template.clone(),
            image,
            view_index: p.view,
            view,
            template: vec3s_from_flat(&p.undeformed),
            output: vec3s_from_flat(&p.deformed),
            truth: vec3s_from_flat(&p.truth),
            lattice,
            offsets: vec3s_from_flat(&p.offsets),
            dense: None,
        });
    }
    out.sort_by_key(|g| g.category);
    Ok(out)
}

/// Builds the test dataset with a template sampler and a seed (the seed draws the views).
pub type DatasetFactory<'a> = dyn Fn(Box<dyn TemplateSampler>, u64) -> Result<ShapeViewDataset> + 'a;

/// One image: the template's points moved by the model's offsets, and as they were.
struct Prediction {
    category: Category,
    target: ShapeKey,
    view: usize,
    template: ShapeKey,
    deformed: Vec<f32>,
    undeformed: Vec<f32>,
    truth: Vec<f32>,
    /// `[C * 3]` control-point displacements.
    offsets: Vec<f32>,
}

impl Prediction {
    fn points(&self, undeformed: bool) -> &[f32] {
        if undeformed { &self.undeformed } else { &self.deformed }
    }
}

fn predict(model: &DeformNet, data: &Arc<ShapeViewDataset>, batch: usize, device: &Device) -> Result<Vec<Prediction>> {
    let config = LoaderConfig { batch_size: batch, shuffle: false, seed: 0, drop_last: false, prefetch: 1 };
    let loader = ShapeViewLoader::new(Arc::clone(data), config)?;
    let mut out = Vec::new();
    for b in loader.epoch(0, device) {
        let b = b?;
        let n = b.len();
        let offsets = model.forward(b.images, b.template_voxels);
        let points = ffd_displace_grid(b.template_points.clone(), b.template_basis, offsets.clone())?;
        let points: Vec<f32> = read_vec("evaluate", points)?;
        let offsets: Vec<f32> = read_vec("evaluate", offsets)?;
        let undeformed: Vec<f32> = read_vec("evaluate", b.template_points)?;
        let truth: Vec<f32> = read_vec("evaluate", b.target_points)?;
        let (p, t, o) = (points.len() / n, truth.len() / n, offsets.len() / n);
        for i in 0..n {
            out.push(Prediction {
                category: b.targets[i].category,
                target: b.targets[i].clone(),
                view: b.views[i],
                template: b.templates[i].clone(),
                deformed: points[i * p..(i + 1) * p].to_vec(),
                undeformed: undeformed[i * p..(i + 1) * p].to_vec(),
                truth: truth[i * t..(i + 1) * t].to_vec(),
                offsets: offsets[i * o..(i + 1) * o].to_vec(),
            });
        }
    }
    Ok(out)
}

/// Every method's predictions over the view rounds, each tagged with the methods it is
/// measured as (Ours' prediction is also Rtrv's template), and what the first round keeps.
struct Predicted {
    tagged: Vec<(Vec<Method>, Prediction)>,
    grid: Vec<GridItem>,
    /// Ours' deformations of the first round, for the dense evaluation.
    first_round: Vec<DenseJob>,
    cache: Option<ShapeCache>,
}

fn predict_rounds(
    models: &EvalModels,
    dataset: &DatasetFactory,
    options: &EvalOptions,
    device: &Device,
    progress: &dyn Progress,
) -> Result<Predicted> {
    let mut out = Predicted { tagged: Vec::new(), grid: Vec::new(), first_round: Vec::new(), cache: None };
    progress.start("predict", options.rounds as u64);
    for r in 0..options.rounds {
        let seed = options.seed + r as u64;
        let random = || Box::new(RandomSameCategory { seed }) as Box<dyn TemplateSampler>;
        let probe = dataset(random(), seed)?;
        // One retrieval per round: every model of the round deforms the same templates.
        let sampler = RetrievalSampler::for_images(models.index, models.embedder, &probe, 0, seed)?;
        let variants = models.variants.iter().map(|(n, m)| (Method::Variant(n.clone()), *m));
        for (method, m) in variants.chain(models.emd_trained.map(|m| (Method::EmdTrained, m))) {
            let p = predict(m, &Arc::new(dataset(Box::new(sampler.clone()), seed)?), options.batch_size, device)?;
            out.tagged.extend(p.into_iter().map(|p| (vec![method.clone()], p)));
        }
        let retrieved = Arc::new(probe.with_sampler(Box::new(sampler)));
        let ours = predict(models.model, &retrieved, options.batch_size, device)?;
        if r == 0 {
            out.grid = grid_items(&retrieved, &ours, options.grid_per_category)?;
            out.first_round = ours
                .iter()
                .map(|p| DenseJob {
                    target: p.target.clone(),
                    template: p.template.clone(),
                    offsets: p.offsets.clone(),
                })
                .collect();
            out.cache = Some(retrieved.cache().clone());
        }
        out.tagged.extend(ours.into_iter().map(|p| (vec![Method::Ours, Method::Rtrv], p)));
        if let Some(m) = models.no_retrieval {
            let p = predict(m, &Arc::new(dataset(random(), seed)?), options.batch_size, device)?;
            out.tagged.extend(p.into_iter().map(|p| (vec![Method::NoRtrv, Method::RandomTemplate], p)));
        }
        progress.advance(1);
    }
    progress.finish();
    Ok(out)
}

/// The metrics of every tagged prediction, in order.
fn measure(tagged: &[(Vec<Method>, Prediction)], device: &Device, progress: &dyn Progress) -> Result<Vec<ItemResult>> {
    let jobs: Vec<(&Method, &Prediction)> =
        tagged.iter().flat_map(|(methods, p)| methods.iter().map(move |m| (m, p))).collect();
    progress.start("metrics", jobs.len() as u64);
    let items = jobs
        .par_iter()
        .map(|&(method, p)| {
            let cloud = p.points(method.is_undeformed_template());
            let metrics = point_metrics(&vec3s_from_flat(cloud), &vec3s_from_flat(&p.truth), device)?;
            progress.advance(1);
            Ok(ItemResult {
                method: method.clone(),
                category: p.category,
                target: p.target.id.clone(),
                view: p.view,
                template: p.template.id.clone(),
                metrics,
            })
        })
        .collect::<Result<_>>()?;
    progress.finish();
    Ok(items)
}

/// Table 1, then Table 2 when there are variants and Table 3 with an EMD-trained model.
fn tables(models: &EvalModels, items: &[ItemResult]) -> Vec<ResultRow> {
    let mut rows = table_rows(Table::Table1, items, &[Method::Ours, Method::Rtrv, Method::NoRtrv]);
    if !models.variants.is_empty() {
        let mut ablation = vec![Method::Ours];
        ablation.extend(models.variants.iter().map(|(n, _)| Method::Variant(n.clone())));
        rows.extend(table_rows(Table::Table2, items, &ablation));
    }
    if models.emd_trained.is_some() {
        rows.extend(table_rows(Table::Table3, items, &[Method::Ours, Method::EmdTrained]));
    }
    rows
}

/// Runs every method over `options.rounds` views of each test shape and gathers the tables
/// ([`Table::Table1`]; [`Table::Table2`] with variants; [`Table::Table3`] with an EMD-trained
/// model) and, with [`EvalOptions::dense`], Ours on the dense samples of the first round.
///
/// # Errors
/// Data that fails to load, or clouds that the metrics refuse (unequal sizes, non-finite).
pub fn evaluate_reconstruction(
    models: &EvalModels,
    dataset: &DatasetFactory,
    options: &EvalOptions,
    device: &Device,
    progress: &dyn Progress,
) -> Result<EvalResults> {
    let Predicted { tagged, mut grid, first_round, cache } =
        predict_rounds(models, dataset, options, device, progress)?;
    let items = measure(&tagged, device, progress)?;
    let rows = tables(models, &items);
    let mut dense = Vec::new();
    if let (true, Some(cache)) = (options.dense, cache) {
        let keep: Vec<(ShapeKey, ShapeKey)> = grid.iter().map(|g| (g.target.clone(), g.template_key.clone())).collect();
        let (rows, clouds) = evaluate_dense(&first_round, &keep, &cache, device, progress)?;
        dense = rows;
        for g in &mut grid {
            g.dense = clouds.get(&(g.target.clone(), g.template_key.clone())).cloned();
        }
    }
    Ok(EvalResults { rows, items, dense, grid })
}
