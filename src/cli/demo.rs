//! `deformnet demo`: the main job on the embedded default data, end to end.
//!
//! Generates a few new shapes of each category (a seed the shipped model never saw), renders
//! them, and reconstructs each from one of its images with the shipped model: retrieval of the
//! nearest templates, the predicted deformation, and the retrieved template as it was (Rtrv)
//! for comparison, both measured against the shape's own surface samples.

use std::path::PathBuf;
use std::time::Instant;

use deformnet::data::cache::{ExistingFiles, SampleSet, ShapeCache, prepare_cache};
use deformnet::data::synth::{SynthConfig, write_synthetic};
use deformnet::data::{IndexOptions, ShapeIndex};
use deformnet::eval::{PointMetrics, point_metrics};
use deformnet::geometry::vec3s_from_flat;
use deformnet::progress::Progress;
use deformnet::reconstruct::{ReconstructOptions, Reconstructor};
use deformnet::{Error, Result, io};
use image::RgbaImage;

use super::GlobalArgs;
use super::model::ModelArg;
use super::progress::Bar;
use super::reconstruct::{KnownCd, PREVIEW_HEADERS, write_png, write_result};

#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Output folder (dataset, cache, one folder per image, contact sheet, summary.json).
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    #[command(flatten)]
    pub model: ModelArg,
    /// New synthetic shapes per category.
    #[arg(long, default_value_t = 2)]
    pub per_category: usize,
    /// Seed of the new shapes (the shipped model was trained on seed 0).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// One image's row: target, category found, Ours' and Rtrv's metrics, its summary.
type Row = (deformnet::data::ShapeKey, deformnet::data::Category, PointMetrics, PointMetrics, serde_json::Value);

pub fn run(global: &GlobalArgs, a: DemoArgs) -> Result<()> {
    let started = Instant::now();
    let device = global.device()?;
    let model = a.model.locate()?;
    let reconstructor = Reconstructor::load(&model.path, &device)?;
    let bar = Bar::new();
    let (index, cache) = demo_data(&a, &reconstructor, &bar)?;
    let (rows, sheets) = reconstruct_all(&a, &reconstructor, &index, &cache, &device, &bar)?;
    let mean = print_table(&rows);
    write_contact_sheet(&a.out.join("contact_sheet.png"), &sheets)?;
    let n = rows.len() as f64;
    let fscore_1 = |pick: fn(&Row) -> &PointMetrics| rows.iter().map(|r| pick(r).fscore_1).sum::<f64>() / n;
    let json = serde_json::json!({
        "model": model.path.display().to_string(),
        "seed": a.seed,
        "images": rows.iter().map(|r| r.4.clone()).collect::<Vec<_>>(),
        "mean": {
            "rtrv": { "cd": mean[0], "emd": mean[2], "fscore_1": fscore_1(|r| &r.3) },
            "ours": { "cd": mean[1], "emd": mean[3], "fscore_1": fscore_1(|r| &r.2) },
            "ours_over_rtrv_cd": mean[1] / mean[0],
        },
        "seconds": started.elapsed().as_secs_f64(),
    });
    let summary_path = a.out.join("summary.json");
    io::write_json(&summary_path, &json, "the demo summary")?;
    eprintln!(
        "wrote {}, {} and one folder per image under {} in {:.1} s",
        summary_path.display(),
        a.out.join("contact_sheet.png").display(),
        a.out.join("images").display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// New synthetic shapes (4 views each) and their cache, prepared as the model's bundle says.
fn demo_data(a: &DemoArgs, reconstructor: &Reconstructor, bar: &Bar) -> Result<(ShapeIndex, ShapeCache)> {
    let config = SynthConfig {
        per_category: a.per_category.max(1),
        views: 4,
        seed: a.seed,
        overwrite: true,
        ..Default::default()
    };
    let summary = write_synthetic(a.out.join("data"), &config, bar)?;
    bar.finish();
    let options = IndexOptions { require_renderings: true, ..IndexOptions::default() };
    let index = ShapeIndex::scan(&summary.roots, &options, bar)?;
    let prepare = &reconstructor.config().prepare;
    let cache = ShapeCache::create(a.out.join("cache"), prepare, ExistingFiles::Reuse)
        .or_else(|_| ShapeCache::create(a.out.join("cache"), prepare, ExistingFiles::Rebuild))?;
    prepare_cache(&index, &cache, ExistingFiles::Reuse, bar)?;
    bar.finish();
    Ok((index, cache))
}

/// Reconstructs every shape from its first view, measures Ours and Rtrv against its samples,
/// and writes its folder; the rows and the first preview of each.
fn reconstruct_all(
    a: &DemoArgs,
    reconstructor: &Reconstructor,
    index: &ShapeIndex,
    cache: &ShapeCache,
    device: &burn::tensor::Device,
    bar: &Bar,
) -> Result<(Vec<Row>, Vec<RgbaImage>)> {
    let sparse = reconstructor.config().prepare.sparse_points;
    let mut rows: Vec<Row> = Vec::new();
    let mut sheets: Vec<RgbaImage> = Vec::new();
    bar.start("reconstruct", index.len() as u64);
    for record in index.records() {
        let Some(renderings) = &record.renderings else { continue };
        let view = 0;
        let path =
            renderings.image_path(view).ok_or_else(|| Error::InvalidArgument(format!("{} has no view", record.key)))?;
        let input = io::load_image_rgba(&path)?;
        let t = Instant::now();
        let result = reconstructor.reconstruct(&input, &ReconstructOptions { points: sparse, ..Default::default() })?;
        let ms = t.elapsed().as_secs_f64() * 1e3;
        let truth = vec3s_from_flat(&cache.read_points(&record.key, SampleSet::Sparse)?);
        let r = &result.reconstructions[0];
        let ours = point_metrics(&r.points, &truth, device)?;
        let rtrv = point_metrics(&r.template_points, &truth, device)?;
        let dir = a.out.join("images").join(format!("{}-{}", record.key.category.name(), record.key.id));
        let cd = KnownCd { template: rtrv.cd, result: ours.cd };
        let (mut json, previews) =
            write_result(&dir, &input, &result, reconstructor, &renderings.views()[view], Some(cd))?;
        json["target"] = record.key.id.clone().into();
        json["ours"] = serde_json::to_value(ours).map_err(|e| Error::serialization("Ours' metrics", e))?;
        json["rtrv"] = serde_json::to_value(rtrv).map_err(|e| Error::serialization("Rtrv's metrics", e))?;
        json["reconstruct_ms"] = ms.into();
        sheets.extend(previews.into_iter().take(1));
        rows.push((record.key.clone(), result.category, ours, rtrv, json));
        bar.advance(1);
    }
    bar.finish();
    if rows.is_empty() {
        return Err(Error::InvalidArgument("the demo dataset has no renderings".into()));
    }
    Ok((rows, sheets))
}

/// Prints one line per image and the means; the means (CD Rtrv, CD Ours, EMD Rtrv, EMD Ours).
fn print_table(rows: &[Row]) -> [f64; 4] {
    println!(
        "{:<9} {:<34} {:<9} {:>9} {:>9} {:>9} {:>9}",
        "category", "shape", "found", "CD Rtrv", "CD Ours", "EMD Rtrv", "EMD Ours"
    );
    let mut sum = [0.0f64; 4];
    for (key, category, ours, rtrv, _) in rows {
        println!(
            "{:<9} {:<34} {:<9} {:>9.4} {:>9.4} {:>9.4} {:>9.4}",
            key.category.name(),
            key.id,
            category.name(),
            rtrv.cd,
            ours.cd,
            rtrv.emd,
            ours.emd
        );
        for (s, v) in sum.iter_mut().zip([rtrv.cd, ours.cd, rtrv.emd, ours.emd]) {
            *s += v;
        }
    }
    let n = rows.len() as f64;
    let mean = sum.map(|s| s / n);
    println!("{:<9} {:<34} {:<9} {:>9.4} {:>9.4} {:>9.4} {:>9.4}", "mean", "", "", mean[0], mean[1], mean[2], mean[3]);
    println!(
        "Ours / Rtrv: CD {:.3}, EMD {:.3} (metrics under the hemisphere normalization, 1024 points)",
        mean[1] / mean[0],
        mean[3] / mean[2]
    );
    mean
}

/// All previews stacked (input, retrieved template, reconstruction), under one header band.
fn write_contact_sheet(path: &std::path::Path, sheets: &[RgbaImage]) -> Result<()> {
    let (w, h) = (sheets[0].width(), sheets[0].height());
    let mut contact = RgbaImage::from_pixel(w, h * sheets.len() as u32, image::Rgba([255, 255, 255, 255]));
    for (i, s) in sheets.iter().enumerate() {
        image::imageops::overlay(&mut contact, s, 0, i64::from(h) * i as i64);
    }
    write_png(path, &deformnet::render::label::with_headers(&contact, &PREVIEW_HEADERS)?)
}
