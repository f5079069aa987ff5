//! Reconstruction from one image with a trained model bundle: embed, retrieve the nearest
//! templates of the category, predict the lattice offsets, deform the template's points and mesh.
//!
//! ```no_run
//! # fn f() -> deformnet::Result<()> {
//! use deformnet::reconstruct::{ModelEnvironment, ReconstructOptions, Reconstructor, locate_model};
//! let device = burn::tensor::Device::flex();
//! // The shipped model from any folder (or give a bundle's folder to `Reconstructor::load`).
//! let bundle = locate_model(None, &ModelEnvironment::from_process())?;
//! let model = Reconstructor::load(&bundle.path, &device)?;
//! let photo = image::open("chair.png").map_err(|e| deformnet::Error::format("chair.png", e.to_string()))?.to_rgba8();
//! let (framed, _) = deformnet::data::user_image::frame_object(&photo, None)?;
//! let out = model.reconstruct(&framed, &ReconstructOptions::default())?;
//! println!("{} from template {}", out.category.name(), out.reconstructions[0].template);
//! # Ok(()) }
//! ```

mod bundle;
mod locate;
mod reconstructor;

pub use bundle::{
    BUNDLE_CONFIG_FILE, BUNDLE_FORMAT_VERSION, BUNDLE_SAFETENSORS_FILE, BUNDLE_WEIGHTS_FILE, BundleConfig,
    ExportSource, TEMPLATES_DIR, WeightsFormat, export_bundle,
};
pub use locate::{
    MODEL_ENV_VAR, ModelCandidate, ModelEnvironment, ModelLocation, ModelNotFound, ModelSource, SHIPPED_MODEL_NAME,
    install_bundle, locate_model, source_tree_bundle,
};
pub use reconstructor::{
    CategorySource, ImageReconstruction, ReconstructOptions, Reconstruction, Reconstructor, Timings,
};
