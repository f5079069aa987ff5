//! `deformnet fit`: lattice fits on the embedded default data, no network.
//!
//! Writes the procedural five-category dataset in the ShapeNet / 3D-R2N2 layouts, builds the
//! preprocessing cache, then, per category, fits the FFD lattice of one shape (the template)
//! to another (the target) by gradient descent on the Chamfer distance: the deformation the
//! network learns to predict from an image: every layer below the network, end to end.

use std::path::PathBuf;

use burn::tensor::Tensor;
use deformnet::data::cache::{ExistingFiles, PrepareConfig, SampleSet, ShapeCache, prepare_cache};
use deformnet::data::synth::{SynthConfig, write_synthetic};
use deformnet::data::{Category, IndexOptions, ShapeIndex};
use deformnet::geometry::{PointCloud, vec3s_from_flat};
use deformnet::ops::chamfer::{ChamferOptions, chamfer_distance};
use deformnet::ops::emd::emd_exact;
use deformnet::ops::ffd::FfdBasis;
use deformnet::ops::regularize::DeformRegularizerConfig;
use deformnet::progress::Progress;
use deformnet::render::{Camera, ViewParams, render_points};
use deformnet::{Error, Result, io};

use super::GlobalArgs;
use super::progress::Bar;
use super::tensors::{cloud_tensor, read_f32, scalar};

#[derive(Debug, clap::Args)]
pub struct FitArgs {
    /// Output folder (dataset, cache, fitted clouds, pictures, summary.json).
    #[arg(long, default_value = "out/fit")]
    pub out: PathBuf,
    /// Synthetic shapes per category.
    #[arg(long, default_value_t = 4)]
    pub per_category: usize,
    /// Rendered views per shape.
    #[arg(long, default_value_t = 4)]
    pub views: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Gradient steps of the lattice fit.
    #[arg(long, default_value_t = 150)]
    pub steps: usize,
    /// Adam learning rate of the lattice fit (offsets are in units of the shape's diagonal).
    #[arg(long, default_value_t = 0.01)]
    pub lr: f64,
    /// Multiplies the regularizers' own weights (0.05 on the mean L1 and on the mean smoothness,
    /// `DeformRegularizerConfig`'s defaults) against the mean Chamfer distance: the default 5e-5
    /// gives 2.5e-6 per term. The paper's 0.05 against a Chamfer summed over 1024 points is
    /// 0.0094 (L1) and 0.0070 (smoothness) on these means (`train::deformnet::paper_regularizer`),
    /// so a fit here is far less regularized than training.
    #[arg(long, default_value_t = 5e-5)]
    pub reg_weight: f64,
}

/// Fits lattice offsets so the deformed template matches the target; returns the deformed points.
fn fit(a: &FitArgs, global: &GlobalArgs, template: &[f32], target: &[f32], bar: &Bar) -> Result<Vec<f32>> {
    let device = global.device()?.autodiff();
    let basis = FfdBasis::from_template(&vec3s_from_flat(template), [3, 3, 3], &device)?;
    let target = cloud_tensor(target, &device);
    let reg = DeformRegularizerConfig::new().init()?;
    let mut offsets = Tensor::<3>::zeros([1, 64, 3], &device).require_grad();
    let (b1, b2, eps) = (0.9f64, 0.999f64, 1e-8f64);
    let inner = device.inner();
    let mut m = Tensor::<3>::zeros([1, 64, 3], &inner);
    let mut v = Tensor::<3>::zeros([1, 64, 3], &inner);
    for step in 1..=a.steps {
        let pred = basis.deform(offsets.clone())?;
        let cd = chamfer_distance(pred, target.clone(), &ChamferOptions::default())?.distance.reduced()?;
        let penalty = reg.forward(offsets.clone().reshape([1, 4, 4, 4, 3]))?.total;
        let loss = cd + penalty.mul_scalar(a.reg_weight);
        let grads = loss.backward();
        let g = offsets.grad(&grads).ok_or_else(|| Error::InvalidArgument("no gradient for the offsets".into()))?;
        // Adam on one tensor: no module or optimizer state needed for 192 numbers.
        m = m.mul_scalar(b1) + g.clone().mul_scalar(1.0 - b1);
        v = v.mul_scalar(b2) + g.powf_scalar(2.0).mul_scalar(1.0 - b2);
        let (c1, c2) = (1.0 - b1.powi(step as i32), 1.0 - b2.powi(step as i32));
        let update = m.clone().div_scalar(c1) / (v.clone().div_scalar(c2).sqrt().add_scalar(eps));
        offsets = Tensor::from_inner(offsets.inner() - update.mul_scalar(a.lr)).require_grad();
        bar.advance(1);
    }
    read_f32(basis.deform(offsets)?.inner())
}

fn chamfer_of(a: &[f32], b: &[f32], global: &GlobalArgs) -> Result<f64> {
    let d = global.device()?;
    scalar(chamfer_distance(cloud_tensor(a, &d), cloud_tensor(b, &d), &ChamferOptions::default())?.distance.reduced()?)
}

/// Three point renders side by side: template, fitted, target.
fn picture(clouds: [&[f32]; 3], path: &std::path::Path) -> Result<()> {
    let view = ViewParams {
        azimuth_deg: 45.0,
        elevation_deg: 25.0,
        inplane_deg: 0.0,
        distance: 1.6,
        fov_deg: deformnet::render::R2N2_FOV_DEG,
    };
    let cam = Camera::from_view(&view, 256, 256)?;
    let colors = [[120, 120, 200], [200, 90, 60], [90, 160, 90]];
    let mut sheet = image::RgbaImage::from_pixel(768, 256, image::Rgba([255, 255, 255, 255]));
    for (k, (cloud, color)) in clouds.iter().zip(colors).enumerate() {
        let img = render_points(&vec3s_from_flat(cloud), &cam, color, 1.5);
        image::imageops::overlay(&mut sheet, &img, 256 * k as i64, 0);
    }
    let mut bytes = Vec::new();
    image::DynamicImage::ImageRgba8(sheet)
        .write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
        .map_err(|e| Error::format(path, format!("encoding PNG: {e}")))?;
    io::write_atomic_bytes(path, &bytes)
}

pub fn run(global: &GlobalArgs, a: FitArgs) -> Result<()> {
    let bar = Bar::new();
    let config = SynthConfig {
        per_category: a.per_category.max(2),
        views: a.views,
        seed: a.seed,
        overwrite: true,
        ..Default::default()
    };
    let data_dir = a.out.join("data");
    let summary = write_synthetic(&data_dir, &config, &bar)?;
    bar.finish();
    eprintln!("dataset: {} shapes, {} images under {}", summary.shapes, summary.images, data_dir.display());

    let index = ShapeIndex::scan(&summary.roots, &IndexOptions::default(), &bar)?;
    bar.finish();
    let cache = ShapeCache::create(a.out.join("cache"), &PrepareConfig::default(), ExistingFiles::Reuse)?;
    let prep = prepare_cache(&index, &cache, ExistingFiles::Reuse, &bar)?;
    bar.finish();
    eprintln!("cache: {} prepared, {} reused, {} skipped", prep.prepared, prep.reused, prep.skipped.len());

    let mut rows = Vec::new();
    bar.start("lattice fit", (a.steps * Category::ALL.len()) as u64);
    for category in Category::ALL {
        let keys: Vec<_> =
            index.records().iter().filter(|r| r.key.category == category).map(|r| r.key.clone()).collect();
        let [tk, gk] = [&keys[0], &keys[1]];
        let template = cache.read_points(tk, SampleSet::Sparse)?;
        let target = cache.read_points(gk, SampleSet::Sparse)?;
        let fitted = fit(&a, global, &template, &target, &bar)?;
        let before = chamfer_of(&template, &target, global)?;
        let after = chamfer_of(&fitted, &target, global)?;
        let emd = |x: &[f32]| emd_exact(&vec3s_from_flat(x), &vec3s_from_flat(&target)).map(|r| r.mean_cost());
        let (emd_before, emd_after) = (emd(&template)?, emd(&fitted)?);
        let dir = a.out.join("fit").join(category.name());
        for (name, pts) in [("template", &template), ("fitted", &fitted), ("target", &target)] {
            io::write_points(dir.join(format!("{name}.ply")), &PointCloud::from_flat(pts)?)?;
        }
        picture([&template, &fitted, &target], &dir.join("template_fitted_target.png"))?;
        rows.push(serde_json::json!({
            "category": category.name(), "template": tk.id, "target": gk.id,
            "chamfer_before": before, "chamfer_after": after, "emd_before": emd_before, "emd_after": emd_after,
        }));
    }
    bar.finish();
    println!("{:<10} {:>14} {:>14} {:>12} {:>12}", "category", "CD template", "CD fitted", "EMD templ.", "EMD fitted");
    for r in &rows {
        println!(
            "{:<10} {:>14.6} {:>14.6} {:>12.5} {:>12.5}",
            r["category"].as_str().unwrap_or(""),
            r["chamfer_before"].as_f64().unwrap_or(f64::NAN),
            r["chamfer_after"].as_f64().unwrap_or(f64::NAN),
            r["emd_before"].as_f64().unwrap_or(f64::NAN),
            r["emd_after"].as_f64().unwrap_or(f64::NAN)
        );
    }
    let summary_path = a.out.join("summary.json");
    let json = serde_json::to_vec_pretty(&serde_json::json!({ "seed": a.seed, "steps": a.steps, "fits": rows }))
        .map_err(|e| Error::format(&summary_path, e.to_string()))?;
    io::write_atomic_bytes(&summary_path, &json)?;
    eprintln!("wrote {} (clouds and pictures under {})", summary_path.display(), a.out.join("fit").display());
    Ok(())
}
