//! A downstream app: load an exported model bundle and reconstruct one image, using only the
//! public API.
//!
//! ```text
//! cargo run --example reconstruct_image -- [BUNDLE [IMAGE [OUT.ply]]]
//! ```
//!
//! Defaults: the shipped `models/synth-small`, a freshly generated synthetic chair image, and
//! `reconstruction.ply` in the temporary folder.

use burn::tensor::Device;
use deformnet::data::synth::{SynthConfig, write_synthetic};
use deformnet::data::user_image::frame_object;
use deformnet::geometry::PointCloud;
use deformnet::reconstruct::{ReconstructOptions, Reconstructor};

fn main() -> deformnet::Result<()> {
    deformnet::backend::pin_allocator_thresholds();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let bundle = args.first().cloned().unwrap_or_else(|| format!("{}/models/synth-small", env!("CARGO_MANIFEST_DIR")));
    let scratch = std::env::temp_dir().join("deformnet-example");
    let image_path = match args.get(1) {
        Some(p) => p.into(),
        None => {
            let config = SynthConfig { per_category: 1, views: 1, seed: 11, overwrite: true, ..SynthConfig::default() };
            let roots = write_synthetic(&scratch, &config, &deformnet::progress::NoProgress)?.roots;
            let chairs = roots.renderings.expect("synth writes renderings").join("03001627");
            let shape = std::fs::read_dir(&chairs).map_err(|e| deformnet::Error::io(&chairs, e))?.flatten().next();
            shape.expect("one chair").path().join("rendering").join("00.png")
        }
    };
    let out = args.get(2).map(Into::into).unwrap_or_else(|| scratch.join("reconstruction.ply"));

    let device = Device::flex();
    let model = Reconstructor::load(&bundle, &device)?;
    let photo = deformnet::io::load_image_rgba(&image_path)?;
    let (framed, mask) = frame_object(&photo, None)?;
    let result = model.reconstruct(&framed, &ReconstructOptions { points: 16384, ..ReconstructOptions::default() })?;
    let best = &result.reconstructions[0];
    deformnet::io::write_points(&out, &PointCloud::new(best.points.clone())?)?;
    println!(
        "{}: a {} ({:?} mask), template {} at distance {:.3}; {} points in {}; {:?}",
        image_path.display(),
        result.category.name(),
        mask,
        best.template.id,
        best.distance,
        best.points.len(),
        out.display(),
        result.timings
    );
    Ok(())
}
