//! Reconstruction from one image with a trained model bundle: embed, retrieve the nearest
//! templates of the category, predict the lattice offsets, deform the template's points and mesh.
//!
//! ```no_run
//! # fn f() -> deformnet::Result<()> {
//! use deformnet::reconstruct::{ReconstructOptions, Reconstructor};
//! let device = burn::tensor::Device::flex();
//! let model = Reconstructor::load("models/synth-small", &device)?;
//! let photo = image::open("chair.png").map_err(|e| deformnet::Error::format("chair.png", e.to_string()))?.to_rgba8();
//! let (framed, _) = deformnet::data::user_image::frame_object(&photo, None)?;
//! let out = model.reconstruct(&framed, &ReconstructOptions::default())?;
//! println!("{} from template {}", out.category.name(), out.reconstructions[0].template);
//! # Ok(()) }
//! ```

mod bundle;
mod reconstructor;

pub use bundle::{
    BUNDLE_CONFIG_FILE, BUNDLE_FORMAT_VERSION, BUNDLE_SAFETENSORS_FILE, BUNDLE_WEIGHTS_FILE, BundleConfig,
    ExportSource, TEMPLATES_DIR, WeightsFormat, export_bundle,
};
pub use reconstructor::{
    CategorySource, ImageReconstruction, ReconstructOptions, Reconstruction, Reconstructor, Timings,
};
