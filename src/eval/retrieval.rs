//! The retrieval embedding's figures (issue targets): category accuracy of test views on
//! the train index, the same on test views rendered in another look, the Chamfer distance of
//! retrieved versus random same-category templates, and the shapes' own recall.

use burn::prelude::*;
use rayon::prelude::*;
use serde::Serialize;

use crate::data::batch::{RandomSameCategory, TemplatePool, TemplateSampler};
use crate::data::{ShapeKey, ShapeRecord, derive_seed};
use crate::geometry::{Normalization, NormalizationKind, SurfaceNormals, sample_surface};
use crate::ops::chamfer::{ChamferOptions, chamfer_distance};
use crate::progress::Progress;
use crate::retrieval::{
    Embedder, OtherLookBackdrop, RETRIEVAL_CANDIDATES, RetrievalIndex, RetrievalSampler, ViewSelection, ViewSet,
    render_other_look_on, split_view_recall,
};
use crate::{Error, Result};

/// How `evaluate_retrieval` measures the embedding.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RetrievalEvalOptions {
    /// Views per test shape rendered in another look.
    pub look_views: usize,
    /// Surface samples per shape for the Chamfer distances.
    pub points: usize,
    /// Seed of the other-look renderings, the surface samples and the template draws.
    pub seed: u64,
}

impl Default for RetrievalEvalOptions {
    fn default() -> Self {
        RetrievalEvalOptions { look_views: 2, points: 2048, seed: 0 }
    }
}

/// The retrieval embedding's figures on the test split.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RetrievalReport {
    /// Shapes in the index.
    pub index_shapes: usize,
    /// Test shapes with readable views.
    pub test_shapes: usize,
    /// Test views embedded.
    pub test_views: usize,
    /// Category of the top-1 shape equals the view's, no category given.
    pub category_accuracy_top1: f32,
    /// Majority category of the top 5 equals the view's.
    pub category_accuracy_majority5: f32,
    /// Test views rendered in another look.
    pub other_look_views: usize,
    /// Top-1 category accuracy on the other-look views.
    pub other_look_accuracy_top1: f32,
    /// Majority-of-5 category accuracy on the other-look views.
    pub other_look_accuracy_majority5: f32,
    /// Top-1 category accuracy on the same other-look views with every backdrop a checker, then
    /// with every backdrop a gradient (the rest of each look unchanged).
    pub other_look_checker_top1: f32,
    /// Top-1 category accuracy on the other-look views with gradient backdrops.
    pub other_look_gradient_top1: f32,
    /// Mean Chamfer (hemisphere normalization of the test shape) to the template drawn by
    /// [`RetrievalSampler`] from the top 5 of the same category, queried with view 0.
    pub chamfer_retrieved: f32,
    /// The same to a [`RandomSameCategory`] template.
    pub chamfer_random: f32,
    /// `chamfer_retrieved / chamfer_random` (below 1: retrieval beats chance).
    pub chamfer_ratio: f32,
    /// Test views against an index of test shapes (keys from even views, odd views query).
    pub self_recall_at_1: f32,
    /// Recall at 5 of the same split-view queries.
    pub self_recall_at_5: f32,
}

fn accuracy(index: &RetrievalIndex, queries: &[(ShapeKey, Vec<f32>)]) -> Result<[f32; 2]> {
    let dim = index.dim();
    let (mut top1, mut major, mut n) = (0usize, 0usize, 0usize);
    for (key, emb) in queries {
        for q in emb.chunks_exact(dim) {
            let r = index.query(q, None, RETRIEVAL_CANDIDATES)?;
            top1 += usize::from(r.hits.first().is_some_and(|h| h.key.category == key.category));
            major += usize::from(r.category == key.category);
            n += 1;
        }
    }
    Ok([top1 as f32 / n.max(1) as f32, major as f32 / n.max(1) as f32])
}

/// Each test view's embedding (one entry per shape, its views' embeddings concatenated),
/// plain and rendered in another look: with the look's own backdrop, then with every backdrop
/// a checker, then a gradient.
struct Embedded {
    clean: Vec<(ShapeKey, Vec<f32>)>,
    other: Vec<(ShapeKey, Vec<f32>)>,
    by_family: [Vec<(ShapeKey, Vec<f32>)>; 2],
}

fn embed_views<'a>(
    embedder: &Embedder,
    views: &ViewSet,
    record: &dyn Fn(&ShapeKey) -> Option<&'a ShapeRecord>,
    options: &RetrievalEvalOptions,
    progress: &dyn Progress,
) -> Result<Embedded> {
    progress.start("embed test", views.len() as u64);
    let mut out = Embedded { clean: Vec::new(), other: Vec::new(), by_family: [Vec::new(), Vec::new()] };
    let families = [OtherLookBackdrop::Checker, OtherLookBackdrop::Gradient];
    for (i, key) in views.shapes().iter().enumerate() {
        out.clean.push((key.clone(), embedder.embed_rgba(views.views(i))?));
        let r = record(key).ok_or_else(|| Error::InvalidArgument(format!("{key} has no record")))?;
        let rendered = r.renderings.as_ref().map(|s| s.views().to_vec()).unwrap_or_default();
        let mesh = r.read_mesh()?;
        let render = |family: Option<OtherLookBackdrop>| -> Result<Vec<image::RgbaImage>> {
            rendered
                .iter()
                .take(options.look_views)
                .enumerate()
                .map(|(v, view)| {
                    render_other_look_on(&mesh, view, derive_seed(&[options.seed, key.stable_hash(), v as u64]), family)
                })
                .collect()
        };
        out.other.push((key.clone(), embedder.embed_rgba(&render(None)?)?));
        for (embedded, family) in out.by_family.iter_mut().zip(families) {
            embedded.push((key.clone(), embedder.embed_rgba(&render(Some(family))?)?));
        }
        progress.advance(1);
    }
    progress.finish();
    Ok(out)
}

/// Mean Chamfer of each test shape to its retrieved template (queried with its first view's
/// embedding) and to a random same-category one, under the test shape's hemisphere normalization.
fn template_chamfers<'a>(
    index: &RetrievalIndex,
    clean: &[(ShapeKey, Vec<f32>)],
    record: &(dyn Fn(&ShapeKey) -> Option<&'a ShapeRecord> + Sync),
    options: &RetrievalEvalOptions,
    progress: &dyn Progress,
) -> Result<(f32, f32)> {
    let dim = index.dim();
    let queries: Vec<(ShapeKey, Vec<f32>)> = clean.iter().map(|(k, e)| (k.clone(), e[..dim].to_vec())).collect();
    let sampler = RetrievalSampler::new(index, &queries, RETRIEVAL_CANDIDATES, options.seed)?;
    let random = RandomSameCategory { seed: options.seed };
    let pool = TemplatePool::new(index.shapes().to_vec());
    let pairs: Vec<(ShapeKey, ShapeKey, ShapeKey)> = queries
        .iter()
        .filter_map(|(k, _)| {
            let a = sampler.choose(k, &pool, 0)?;
            let b = random.choose(k, &pool, 0)?;
            Some((k.clone(), pool.keys()[a].clone(), pool.keys()[b].clone()))
        })
        .collect();
    let points = |k: &ShapeKey| -> Result<Vec<[f32; 3]>> {
        let r = record(k).ok_or_else(|| Error::InvalidArgument(format!("{k} has no record")))?;
        Ok(sample_surface(&r.read_mesh()?, options.points, options.seed, SurfaceNormals::Omit)?.points().to_vec())
    };
    progress.start("chamfer", pairs.len() as u64);
    let clouds: Vec<[Vec<f32>; 3]> = pairs
        .par_iter()
        .map(|(t, a, b)| {
            let target = points(t)?;
            let n = Normalization::fit(NormalizationKind::Hemisphere, &target)?;
            let flat = |p: &[[f32; 3]]| p.iter().flat_map(|&q| n.apply_point(q)).collect::<Vec<f32>>();
            let out = [flat(&target), flat(&points(a)?), flat(&points(b)?)];
            progress.advance(1);
            Ok(out)
        })
        .collect::<Result<_>>()?;
    progress.finish();
    let device = Device::flex();
    let stack = |j: usize| {
        let flat: Vec<f32> = clouds.iter().flat_map(|c| c[j].clone()).collect();
        Tensor::<3>::from_data(TensorData::new(flat, [clouds.len(), options.points, 3]), &device)
    };
    let mean_chamfer = |j: usize| -> Result<f32> {
        let d = chamfer_distance(stack(0), stack(j), &ChamferOptions::default())?.distance.reduced()?;
        Ok(d.into_scalar::<f32>())
    };
    Ok((mean_chamfer(1)?, mean_chamfer(2)?))
}

/// `test` records need renderings and meshes; `index_records` must include the records (with
/// meshes) of the index's shapes.
pub fn evaluate_retrieval(
    embedder: &Embedder,
    index: &RetrievalIndex,
    test: &[&ShapeRecord],
    index_records: &[&ShapeRecord],
    options: &RetrievalEvalOptions,
    progress: &dyn Progress,
) -> Result<RetrievalReport> {
    let (views, skipped) = ViewSet::load(test, ViewSelection::all(), progress);
    if views.is_empty() {
        return Err(Error::InvalidArgument(format!("no test shape with readable views ({} skipped)", skipped.len())));
    }
    let record = |k: &ShapeKey| test.iter().chain(index_records).find(|r| &r.key == k).copied();
    let Embedded { clean, other, by_family } = embed_views(embedder, &views, &record, options, progress)?;
    let [category_accuracy_top1, category_accuracy_majority5] = accuracy(index, &clean)?;
    let [other_look_accuracy_top1, other_look_accuracy_majority5] = accuracy(index, &other)?;
    let [other_look_checker_top1, _] = accuracy(index, &by_family[0])?;
    let [other_look_gradient_top1, _] = accuracy(index, &by_family[1])?;
    let self_recall = split_view_recall(index.config(), &clean, &[1, 5])?;
    let (chamfer_retrieved, chamfer_random) = template_chamfers(index, &clean, &record, options, progress)?;
    let dim = index.dim();
    Ok(RetrievalReport {
        index_shapes: index.len(),
        test_shapes: views.len(),
        test_views: views.view_count(),
        category_accuracy_top1,
        category_accuracy_majority5,
        other_look_views: other.iter().map(|(_, e)| e.len() / dim).sum(),
        other_look_accuracy_top1,
        other_look_accuracy_majority5,
        other_look_checker_top1,
        other_look_gradient_top1,
        chamfer_retrieved,
        chamfer_random,
        chamfer_ratio: chamfer_retrieved / chamfer_random,
        self_recall_at_1: self_recall[0],
        self_recall_at_5: self_recall[1],
    })
}
