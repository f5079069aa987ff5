//! Datasets: ShapeNet / 3D-R2N2 layouts, the procedural generator, the preprocessing cache
//! and training batches.
//!
//! Typical flow: [`ShapeIndex::scan`] the [`DatasetRoots`], split it with
//! [`Split::r2n2`] (or [`Split::read`]), build the [`cache`] with
//! [`cache::prepare_cache`], then stream [`batch::ShapeViewBatch`]es with a
//! [`batch::ShapeViewLoader`].

pub mod batch;
pub mod cache;
mod category;
mod index;
mod key;
pub mod layout;
mod roots;
mod selection;
mod shapenet_rendering;
mod skipped;
mod split;
pub mod synth;
pub mod user_image;

pub use category::Category;
pub use index::{IndexOptions, ShapeIndex, ShapeRecord};
pub use key::ShapeKey;
pub(crate) use key::{FNV_OFFSET, derive_seed, fnv1a};
pub use layout::ShapeNetVersion;
pub use roots::{DatasetRoots, SYNTH_RENDERING_DIR, SYNTH_SHAPENET_DIR, SYNTH_VOXEL_DIR};
pub use selection::{scan_rendered, spread};
pub use shapenet_rendering::RenderingSet;
pub use skipped::{Skipped, summarize_skipped};
pub use split::{R2N2_TRAIN_FRACTION, Split, Subset};
