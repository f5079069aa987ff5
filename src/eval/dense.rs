//! Dense output: the model is trained on the cache's sparse points (1024 by default), but its
//! deformation is a lattice, so it moves any number of template points (samples outside the
//! lattice's box, which is fitted to the sparse points, follow the same polynomial map). Here it moves the template's dense
//! samples (16384 in the default cache), measured against the truth's dense samples.

use std::collections::{BTreeMap, HashMap};

use burn::prelude::*;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::metrics::{DenseMetrics, dense_metrics};
use super::results::RowCategory;
use crate::Result;
use crate::data::cache::{SampleSet, ShapeCache};
use crate::data::{Category, ShapeKey};
use crate::geometry::{FfdLattice, Vec3, vec3s_from_flat};
use crate::progress::Progress;

/// One image's deformation: which template, for which target, by which offsets.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseJob {
    /// The shape in the image.
    pub target: ShapeKey,
    /// The template deformed for it.
    pub template: ShapeKey,
    /// `[C * 3]` control-point displacements, as the model predicted them.
    pub offsets: Vec<f32>,
}

/// The dense clouds of one image: the template's samples undeformed and deformed, the truth's.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseClouds {
    /// The template's dense samples, undeformed.
    pub template: Vec<Vec3>,
    /// The template's dense samples, deformed by the image's offsets.
    pub output: Vec<Vec3>,
    /// The ground truth's dense samples.
    pub truth: Vec<Vec3>,
}

/// Per category (or the mean over the category means): Ours and Rtrv on the dense samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DenseRow {
    /// The category covered, or the mean.
    pub category: RowCategory,
    /// Points per cloud.
    pub points: usize,
    /// Ours: the deformed dense samples against the truth's.
    pub ours: DenseMetrics,
    /// Rtrv: the undeformed dense samples against the truth's.
    pub rtrv: DenseMetrics,
    /// Images measured (summed over the categories for the mean row).
    pub n_images: usize,
}

/// The FFD lattice of a cached template (its box and the cache's degree).
///
/// # Errors
/// A cache entry that cannot be read.
pub fn template_lattice(cache: &ShapeCache, key: &ShapeKey) -> Result<FfdLattice> {
    FfdLattice::new(cache.read(key)?.ffd_box, cache.config().ffd_degree)
}

/// The dense clouds of one job.
///
/// # Errors
/// Cache entries that cannot be read, or offsets that do not fit the lattice.
pub fn dense_clouds(cache: &ShapeCache, job: &DenseJob) -> Result<DenseClouds> {
    let shape = cache.read(&job.template)?;
    let lattice = FfdLattice::new(shape.ffd_box, cache.config().ffd_degree)?;
    let template = vec3s_from_flat(&shape.dense_points);
    let output = lattice.deform_points(&template, &vec3s_from_flat(&job.offsets))?;
    let truth = vec3s_from_flat(&cache.read_points(&job.target, SampleSet::Dense)?);
    Ok(DenseClouds { template, output, truth })
}

/// Ours (the deformed dense samples) and Rtrv (undeformed) against the truth's dense samples,
/// per category and mean; and the clouds of the jobs whose `(target, template)` is in `keep`.
///
/// # Errors
/// As [`dense_clouds`] and [`dense_metrics`].
pub fn evaluate_dense(
    jobs: &[DenseJob],
    keep: &[(ShapeKey, ShapeKey)],
    cache: &ShapeCache,
    device: &Device,
    progress: &dyn Progress,
) -> Result<(Vec<DenseRow>, HashMap<(ShapeKey, ShapeKey), DenseClouds>)> {
    progress.start("dense", jobs.len() as u64);
    let measured: Vec<(Category, DenseMetrics, DenseMetrics, usize, Option<DenseClouds>)> = jobs
        .par_iter()
        .map(|job| {
            let clouds = dense_clouds(cache, job)?;
            let ours = dense_metrics(&clouds.output, &clouds.truth, device)?;
            let rtrv = dense_metrics(&clouds.template, &clouds.truth, device)?;
            progress.advance(1);
            let kept = keep.contains(&(job.target.clone(), job.template.clone())).then_some(clouds.clone());
            Ok((job.target.category, ours, rtrv, clouds.output.len(), kept))
        })
        .collect::<Result<_>>()?;
    progress.finish();
    let mut by_category: BTreeMap<Category, Vec<(DenseMetrics, DenseMetrics, usize)>> = BTreeMap::new();
    let mut clouds = HashMap::new();
    for ((c, ours, rtrv, points, kept), job) in measured.into_iter().zip(jobs) {
        by_category.entry(c).or_default().push((ours, rtrv, points));
        if let Some(k) = kept {
            clouds.insert((job.target.clone(), job.template.clone()), k);
        }
    }
    let mean = |ms: &[DenseMetrics]| {
        let n = ms.len().max(1) as f64;
        DenseMetrics {
            cd: ms.iter().map(|m| m.cd).sum::<f64>() / n,
            fscore_1: ms.iter().map(|m| m.fscore_1).sum::<f64>() / n,
            fscore_2: ms.iter().map(|m| m.fscore_2).sum::<f64>() / n,
        }
    };
    let mut rows: Vec<DenseRow> = by_category
        .iter()
        .map(|(c, group)| DenseRow {
            category: RowCategory::Category(*c),
            points: group[0].2,
            ours: mean(&group.iter().map(|g| g.0).collect::<Vec<_>>()),
            rtrv: mean(&group.iter().map(|g| g.1).collect::<Vec<_>>()),
            n_images: group.len(),
        })
        .collect();
    if !rows.is_empty() {
        rows.push(DenseRow {
            category: RowCategory::Mean,
            points: rows[0].points,
            ours: mean(&rows.iter().map(|r| r.ours).collect::<Vec<_>>()),
            rtrv: mean(&rows.iter().map(|r| r.rtrv).collect::<Vec<_>>()),
            n_images: rows.iter().map(|r| r.n_images).sum(),
        });
    }
    Ok((rows, clouds))
}

/// The dense rows as Markdown, with Ours/Rtrv and, where `sparse_ours_cd` gives it, Ours' CD at
/// the training resolution (`sparse_points`) beside the dense one.
pub fn dense_markdown(
    rows: &[DenseRow],
    sparse_points: usize,
    sparse_ours_cd: &dyn Fn(RowCategory) -> Option<f64>,
) -> String {
    let points = rows.first().map_or(0, |r| r.points);
    let mut s = format!(
        "| category | Ours CD ({points}) | Rtrv CD ({points}) | Ours/Rtrv CD | Ours CD ({sparse_points}) | Ours F@1% | Rtrv F@1% | images |\n\
         |---|---|---|---|---|---|---|---|\n"
    );
    for r in rows {
        let ratio = if r.rtrv.cd > 0.0 { format!("{:.3}", r.ours.cd / r.rtrv.cd) } else { "-".into() };
        let sparse = sparse_ours_cd(r.category).map_or("-".into(), |v| format!("{v:.4}"));
        s += &format!(
            "| {} | {:.4} | {:.4} | {ratio} | {sparse} | {:.3} | {:.3} | {} |\n",
            r.category, r.ours.cd, r.rtrv.cd, r.ours.fscore_1, r.rtrv.fscore_1, r.n_images
        );
    }
    s
}
