//! The paper's tables on any dataset: per category and mean, Chamfer, EMD and F-scores of
//! Ours (the model deforming a template retrieved by the image), Rtrv (that template undeformed)
//! and No Rtrv (a model trained with random templates, given a random same-category template)
//! for Table 1; the ablations of Table 2 and the EMD-trained model of Table 3 on the same
//! retrieved templates; and Ours on the templates' dense samples.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;

use burn::prelude::*;
use rayon::prelude::*;
use serde::Serialize;

use super::dense::{DenseClouds, DenseJob, DenseRow, evaluate_dense, template_lattice};
use super::metrics::{PointMetrics, point_metrics};
use crate::Result;
use crate::data::batch::{LoaderConfig, RandomSameCategory, ShapeViewDataset, ShapeViewLoader, TemplateSampler};
use crate::data::{Category, ShapeKey};
use crate::geometry::{FfdLattice, Vec3, vec3s_from_flat};
use crate::model::DeformNet;
use crate::ops::ffd::ffd_displace_grid;
use crate::ops::host::read_vec;
use crate::progress::Progress;
use crate::retrieval::{Embedder, RetrievalIndex, RetrievalSampler};

/// The compared reconstructions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
pub enum Method {
    /// The model on a template drawn from the image's 5 nearest shapes of the category.
    Ours,
    /// That template, undeformed.
    Rtrv,
    /// The model trained with random templates, on a random template of the category.
    NoRtrv,
    /// A model trained with the EMD loss, on Ours' templates (Table 3).
    EmdTrained,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Ours => "Ours",
            Method::Rtrv => "Rtrv",
            Method::NoRtrv => "No Rtrv",
            Method::EmdTrained => "EMD-trained",
        }
    }
}

/// The items' name for No Rtrv's random templates, undeformed (the sensitivity figure's x axis).
pub const RANDOM_TEMPLATE: &str = "random template";

/// What is evaluated.
pub struct EvalModels<'a> {
    pub model: &'a DeformNet,
    pub no_retrieval: Option<&'a DeformNet>,
    /// Other models on the same retrieved templates (the ablations), by name.
    pub variants: Vec<(String, &'a DeformNet)>,
    /// The model trained with the EMD loss (Table 3), on the same retrieved templates.
    pub emd_trained: Option<&'a DeformNet>,
    pub embedder: &'a Embedder,
    pub index: &'a RetrievalIndex,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvalOptions {
    /// Views per test shape: round `r` draws one view per shape with seed `seed + r`.
    pub rounds: usize,
    pub batch_size: usize,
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

/// One image's reconstruction by one method.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ItemResult {
    /// [`Method::name`], or a variant's name.
    pub method: String,
    pub category: &'static str,
    pub target: String,
    pub view: usize,
    pub template: String,
    #[serde(flatten)]
    pub metrics: PointMetrics,
}

/// Means over the images of one category (or `"mean"`: over the category means) for one method.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResultRow {
    pub table: &'static str,
    pub method: String,
    pub category: String,
    pub cd: f64,
    pub emd: f64,
    pub fscore_1: f64,
    pub fscore_2: f64,
    pub n_shapes: usize,
    pub n_images: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalResults {
    pub rows: Vec<ResultRow>,
    pub items: Vec<ItemResult>,
    /// Ours and Rtrv on the dense samples (empty unless [`EvalOptions::dense`]).
    pub dense: Vec<DenseRow>,
    /// The first images of each category (first view round), for the visual grid.
    #[serde(skip)]
    pub grid: Vec<GridItem>,
}

/// One image of the visual grid: the input as a file, its camera, the three clouds, and what
/// deforms the template's dense samples and mesh the same way (its lattice and offsets).
#[derive(Debug, Clone, PartialEq)]
pub struct GridItem {
    pub category: Category,
    pub target: ShapeKey,
    pub template_key: ShapeKey,
    pub image: std::path::PathBuf,
    pub view: crate::render::ViewParams,
    pub template: Vec<Vec3>,
    pub output: Vec<Vec3>,
    pub truth: Vec<Vec3>,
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

/// Runs every method over `options.rounds` views of each test shape and gathers the tables
/// (`table1`; `table2` with variants; `table3` with an EMD-trained model) and, with
/// [`EvalOptions::dense`], Ours on the dense samples of the first round.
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
    let mut predictions: Vec<(Vec<(String, bool)>, Prediction)> = Vec::new();
    let mut grid = Vec::new();
    let mut first_round = Vec::new();
    let mut cache = None;
    // (method name, whether it shows the undeformed template) per prediction.
    let name = |m: Method| (m.name().to_string(), m == Method::Rtrv);
    progress.start("predict", options.rounds as u64);
    for r in 0..options.rounds {
        let seed = options.seed + r as u64;
        let random = || Box::new(RandomSameCategory { seed }) as Box<dyn TemplateSampler>;
        let probe = dataset(random(), seed)?;
        // One retrieval per round: every model of the round deforms the same templates.
        let sampler = RetrievalSampler::for_images(models.index, models.embedder, &probe, 0, seed)?;
        let emd = models.emd_trained.map(|m| (Method::EmdTrained.name().to_string(), m));
        for (variant, m) in models.variants.iter().map(|(n, m)| (n.clone(), *m)).chain(emd) {
            let p = predict(m, &Arc::new(dataset(Box::new(sampler.clone()), seed)?), options.batch_size, device)?;
            predictions.extend(p.into_iter().map(|p| (vec![(variant.clone(), false)], p)));
        }
        let retrieved = Arc::new(probe.with_sampler(Box::new(sampler)));
        let ours = predict(models.model, &retrieved, options.batch_size, device)?;
        if r == 0 {
            grid = grid_items(&retrieved, &ours, options.grid_per_category)?;
            first_round = ours
                .iter()
                .map(|p| DenseJob {
                    target: p.target.clone(),
                    template: p.template.clone(),
                    offsets: p.offsets.clone(),
                })
                .collect();
            cache = Some(retrieved.cache().clone());
        }
        predictions.extend(ours.into_iter().map(|p| (vec![name(Method::Ours), name(Method::Rtrv)], p)));
        if let Some(m) = models.no_retrieval {
            let p = predict(m, &Arc::new(dataset(random(), seed)?), options.batch_size, device)?;
            let random = (RANDOM_TEMPLATE.to_string(), true);
            predictions.extend(p.into_iter().map(|p| (vec![name(Method::NoRtrv), random.clone()], p)));
        }
        progress.advance(1);
    }
    progress.finish();

    let jobs: Vec<(&(String, bool), &Prediction)> =
        predictions.iter().flat_map(|(methods, p)| methods.iter().map(move |m| (m, p))).collect();
    progress.start("metrics", jobs.len() as u64);
    let items: Vec<ItemResult> = jobs
        .par_iter()
        .map(|&((method, undeformed), p)| {
            let metrics = point_metrics(&vec3s_from_flat(p.points(*undeformed)), &vec3s_from_flat(&p.truth), device)?;
            progress.advance(1);
            Ok(ItemResult {
                method: method.clone(),
                category: p.category.name(),
                target: p.target.id.clone(),
                view: p.view,
                template: p.template.id.clone(),
                metrics,
            })
        })
        .collect::<Result<_>>()?;
    progress.finish();
    let mut rows = table_rows("table1", &items, &[Method::Ours.name(), Method::Rtrv.name(), Method::NoRtrv.name()]);
    let mut ablation = vec![Method::Ours.name()];
    ablation.extend(models.variants.iter().map(|(n, _)| n.as_str()));
    if ablation.len() > 1 {
        rows.extend(table_rows("table2", &items, &ablation));
    }
    if models.emd_trained.is_some() {
        rows.extend(table_rows("table3", &items, &[Method::Ours.name(), Method::EmdTrained.name()]));
    }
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

/// `(x, y)` CD pairs over the images that both methods reconstructed.
pub fn paired_cd(items: &[ItemResult], x: &str, y: &str) -> Vec<(f64, f64)> {
    let key = |i: &ItemResult| (i.target.clone(), i.view);
    let xs: BTreeMap<(String, usize), f64> =
        items.iter().filter(|i| i.method == x).map(|i| (key(i), i.metrics.cd)).collect();
    items.iter().filter(|i| i.method == y).filter_map(|i| xs.get(&key(i)).map(|&cx| (cx, i.metrics.cd))).collect()
}

/// Per-category means of each of `methods` (in that order), then the mean of the category means.
pub fn table_rows(table: &'static str, items: &[ItemResult], methods: &[&str]) -> Vec<ResultRow> {
    let mut groups: BTreeMap<(usize, usize), Vec<&ItemResult>> = BTreeMap::new();
    for it in items {
        let Some(m) = methods.iter().position(|m| *m == it.method) else { continue };
        let c = Category::ALL.iter().position(|c| c.name() == it.category).unwrap_or(0);
        groups.entry((m, c)).or_default().push(it);
    }
    let mut rows = Vec::new();
    let mut by_method: BTreeMap<usize, Vec<ResultRow>> = BTreeMap::new();
    for ((m, c), group) in &groups {
        let n = group.len() as f64;
        let mean = |f: &dyn Fn(&PointMetrics) -> f64| group.iter().map(|i| f(&i.metrics)).sum::<f64>() / n;
        let shapes: BTreeSet<&str> = group.iter().map(|i| i.target.as_str()).collect();
        let row = ResultRow {
            table,
            method: methods[*m].to_string(),
            category: Category::ALL[*c].name().to_string(),
            cd: mean(&|m| m.cd),
            emd: mean(&|m| m.emd),
            fscore_1: mean(&|m| m.fscore_1),
            fscore_2: mean(&|m| m.fscore_2),
            n_shapes: shapes.len(),
            n_images: group.len(),
        };
        by_method.entry(*m).or_default().push(row.clone());
        rows.push(row);
    }
    for (m, cats) in by_method {
        let n = cats.len() as f64;
        let mean = |f: &dyn Fn(&ResultRow) -> f64| cats.iter().map(f).sum::<f64>() / n;
        rows.push(ResultRow {
            table,
            method: methods[m].to_string(),
            category: "mean".into(),
            cd: mean(&|r| r.cd),
            emd: mean(&|r| r.emd),
            fscore_1: mean(&|r| r.fscore_1),
            fscore_2: mean(&|r| r.fscore_2),
            n_shapes: cats.iter().map(|r| r.n_shapes).sum(),
            n_images: cats.iter().map(|r| r.n_images).sum(),
        });
    }
    rows
}

/// A table of `rows` as Markdown: per category, CD and EMD of each method and each method's CD
/// over `baseline`'s, then the F-scores.
pub fn table_markdown(rows: &[ResultRow], baseline: &str) -> String {
    let mut methods: Vec<&str> = Vec::new();
    let mut categories: Vec<&str> = Vec::new();
    for r in rows {
        if !methods.contains(&r.method.as_str()) {
            methods.push(&r.method);
        }
        if !categories.contains(&r.category.as_str()) {
            categories.push(&r.category);
        }
    }
    let get = |m: &str, c: &str| rows.iter().find(|r| r.method == m && r.category == c);
    let others: Vec<&str> = methods.iter().copied().filter(|m| *m != baseline).collect();
    let head = |metric: &str, ms: &[&str]| ms.iter().map(|m| format!("{m} {metric}")).collect::<Vec<_>>().join(" | ");
    let ratios = others.iter().map(|m| format!("{m}/{baseline} CD")).collect::<Vec<_>>().join(" | ");
    let mut s = format!("| category | {} | {} | {ratios} | shapes |\n", head("CD", &methods), head("EMD", &methods));
    s += &format!("|---|{}---|\n", "---|".repeat(2 * methods.len() + others.len()));
    for c in &categories {
        let cell = |m: &str, f: fn(&ResultRow) -> f64| get(m, c).map_or("-".into(), |r| format!("{:.4}", f(r)));
        let cds: Vec<String> = methods.iter().map(|m| cell(m, |r| r.cd)).collect();
        let emds: Vec<String> = methods.iter().map(|m| cell(m, |r| r.emd)).collect();
        let ratio: Vec<String> = others
            .iter()
            .map(|m| match (get(m, c), get(baseline, c)) {
                (Some(o), Some(t)) if t.cd > 0.0 => format!("{:.3}", o.cd / t.cd),
                _ => "-".into(),
            })
            .collect();
        let shapes = get(methods[0], c).map_or(0, |r| r.n_shapes);
        s += &format!("| {c} | {} | {} | {} | {shapes} |\n", cds.join(" | "), emds.join(" | "), ratio.join(" | "));
    }
    s += &format!("\n| category | {} | {} |\n", head("F@1%", &methods), head("F@2%", &methods));
    s += &format!("|---|{}\n", "---|".repeat(2 * methods.len()));
    for c in &categories {
        let cell = |m: &str, f: fn(&ResultRow) -> f64| get(m, c).map_or("-".into(), |r| format!("{:.3}", f(r)));
        let f1: Vec<String> = methods.iter().map(|m| cell(m, |r| r.fscore_1)).collect();
        let f2: Vec<String> = methods.iter().map(|m| cell(m, |r| r.fscore_2)).collect();
        s += &format!("| {c} | {} | {} |\n", f1.join(" | "), f2.join(" | "));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn item(method: Method, category: Category, target: &str, cd: f64) -> ItemResult {
        ItemResult {
            method: method.name().to_string(),
            category: category.name(),
            target: target.into(),
            view: 0,
            template: "t".into(),
            metrics: PointMetrics { cd, emd: 2.0 * cd, fscore_1: 0.5, fscore_2: 1.0 },
        }
    }

    /// Category rows are means over images, the "mean" row the mean of the category rows, and
    /// the Markdown shows the same numbers.
    #[test]
    fn rows_average_images_then_categories_and_the_markdown_matches() {
        let items = vec![
            item(Method::Ours, Category::Chair, "a", 1.0),
            item(Method::Ours, Category::Chair, "a", 3.0),
            item(Method::Ours, Category::Car, "b", 6.0),
            item(Method::Rtrv, Category::Chair, "a", 4.0),
            item(Method::Rtrv, Category::Car, "b", 8.0),
        ];
        let rows = table_rows("table1", &items, &["Ours", "Rtrv", "No Rtrv"]);
        let find = |m: &str, c: &str| rows.iter().find(|r| r.method == m && r.category == c).unwrap();
        assert_eq!(
            (find("Ours", "chair").cd, find("Ours", "chair").n_images, find("Ours", "chair").n_shapes),
            (2.0, 2, 1)
        );
        assert_eq!(find("Ours", "mean").cd, 4.0); // (2 + 6) / 2, not (1 + 3 + 6) / 3
        assert_eq!(find("Rtrv", "mean").emd, 12.0);
        let md = table_markdown(&rows, "Rtrv");
        assert!(md.contains("| chair | 2.0000 | 4.0000 | 4.0000 | 8.0000 | 0.500 | 1 |"), "{md}");
        assert!(md.contains("| mean | 4.0000 | 6.0000 | 8.0000 | 12.0000 | 0.667 |"), "{md}");
    }
}
