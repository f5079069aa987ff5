//! `deformnet distance A B`: one point-set metric between two point files, as JSON.

use std::path::PathBuf;
use std::time::Instant;

use clap::ValueEnum;
use deformnet::geometry::{Normalization, NormalizationKind};
use deformnet::ops::BatchReduction;
use deformnet::ops::chamfer::{ChamferOptions, chamfer_distance, fscore};
use deformnet::ops::emd::{EmdMethod, emd_distance};
use deformnet::{Error, Result, io};

use super::GlobalArgs;
use super::tensors::{cloud_tensor, scalar};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Metric {
    /// Chamfer distance: squared L2, mean over points, both directions summed.
    Chamfer,
    /// Exact Earth Mover's distance: mean L2 distance of the optimal bijection (equal counts).
    Emd,
    /// Approximate EMD from an epsilon-scaling auction (within 1% of the optimum).
    EmdApprox,
    /// F-score at --threshold (L2 distance).
    Fscore,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum NormalizeArg {
    /// Use the coordinates as they are.
    None,
    /// Fit the PSGN-style hemisphere normalization on B (the ground truth) and apply it to both.
    Hemisphere,
}

#[derive(Debug, clap::Args)]
pub struct DistanceArgs {
    /// First point set (the prediction): .ply or .npy of shape N x 3.
    pub a: PathBuf,
    /// Second point set (the ground truth): .ply or .npy of shape M x 3.
    pub b: PathBuf,
    #[arg(long, value_enum, default_value_t = Metric::Chamfer)]
    pub metric: Metric,
    /// Distance threshold for the F-score, in the (normalized) units of the clouds.
    #[arg(long, default_value_t = 0.01)]
    pub threshold: f32,
    #[arg(long, value_enum, default_value_t = NormalizeArg::None)]
    pub normalize: NormalizeArg,
}

pub fn run(global: &GlobalArgs, a: DistanceArgs) -> Result<()> {
    let (mut pa, mut pb) = (io::read_points(&a.a)?, io::read_points(&a.b)?);
    if a.normalize == NormalizeArg::Hemisphere {
        let n = Normalization::fit(NormalizationKind::Hemisphere, pb.points()).map_err(|e| e.in_file(&a.b))?;
        pa = n.apply_points(&pa)?;
        pb = n.apply_points(&pb)?;
    }
    if matches!(a.metric, Metric::Emd | Metric::EmdApprox) && pa.len() != pb.len() {
        return Err(Error::InvalidArgument(format!(
            "EMD needs equal point counts (a bijection): {} has {}, {} has {}; resample them or use chamfer/fscore",
            a.a.display(),
            pa.len(),
            a.b.display(),
            pb.len()
        )));
    }
    let device = global.device()?;
    let start = Instant::now();
    let (x, y) = (cloud_tensor(&pa.to_flat(), &device), cloud_tensor(&pb.to_flat(), &device));
    let mut json = serde_json::json!({
        "metric": a.metric.to_possible_value().map(|v| v.get_name().to_string()),
        "points_a": pa.len(),
        "points_b": pb.len(),
        "backend": global.backend.to_possible_value().map(|v| v.get_name().to_string()),
        "normalize": a.normalize.to_possible_value().map(|v| v.get_name().to_string()),
    });
    match a.metric {
        Metric::Chamfer => {
            let out = chamfer_distance(x, y, &ChamferOptions::default())?;
            json["value"] = scalar(out.distance.reduced()?)?.into();
        }
        Metric::Emd => json["value"] = scalar(emd_distance(x, y, EmdMethod::Exact, BatchReduction::Mean)?)?.into(),
        Metric::EmdApprox => {
            json["value"] = scalar(emd_distance(x, y, EmdMethod::default(), BatchReduction::Mean)?)?.into()
        }
        Metric::Fscore => {
            let f = fscore(x, y, a.threshold)?;
            json["value"] = f64::from(f.fscore[0]).into();
            json["precision"] = f64::from(f.precision[0]).into();
            json["recall"] = f64::from(f.recall[0]).into();
            json["threshold"] = f64::from(a.threshold).into();
        }
    }
    json["seconds"] = start.elapsed().as_secs_f64().into();
    println!("{json}");
    Ok(())
}
