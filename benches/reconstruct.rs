//! Reconstruction with the shipped model (`models/synth-small`), loaded once: one image ->
//! embedding -> retrieval -> offsets -> deformed points (16384 or 1024) and mesh, on flex:
//! `cargo bench --bench reconstruct [-- WORD...]` (the cases whose names contain every WORD).

#[path = "ops/timing.rs"]
mod timing;

use burn::tensor::Device;
use deformnet::data::synth::{SynthConfig, write_synthetic};
use deformnet::reconstruct::{ReconstructOptions, Reconstructor};

fn main() -> deformnet::Result<()> {
    let allocator = timing::steady_state_allocator();
    let filter = timing::Filter::from_args();
    println!("shipped model, flex, {} threads, {allocator}", deformnet::backend::cpu_threads());
    timing::print_header();
    let scratch = tempfile::tempdir().map_err(|e| deformnet::Error::io("temporary folder", e))?;
    let config = SynthConfig { per_category: 1, views: 1, seed: 11, ..SynthConfig::default() };
    let roots = write_synthetic(scratch.path(), &config, &deformnet::progress::NoProgress)?.roots;
    let chairs = roots.renderings.expect("synth writes renderings").join("03001627");
    let shape = std::fs::read_dir(&chairs).map_err(|e| deformnet::Error::io(&chairs, e))?.flatten().next();
    let image = deformnet::io::load_image_rgba(shape.expect("one chair").path().join("rendering").join("00.png"))?;

    let t = std::time::Instant::now();
    let model = Reconstructor::load(concat!(env!("CARGO_MANIFEST_DIR"), "/models/synth-small"), &Device::flex())?;
    println!("{:<52} {:>10.1}", "load the bundle", t.elapsed().as_secs_f64() * 1e3);
    let mut failed = None;
    for (name, points) in
        [("image -> 16384 deformed points and mesh", 16384), ("image -> 1024 deformed points and mesh", 1024)]
    {
        if !filter.matches(name) {
            continue;
        }
        let options = ReconstructOptions { points, ..ReconstructOptions::default() };
        timing::time_case(name, 2, 30, 15.0, || {
            if let Err(e) = model.reconstruct(&image, &options) {
                failed = Some(e);
            }
        });
    }
    failed.map_or(Ok(()), Err)
}
