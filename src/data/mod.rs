//! Datasets: ShapeNet / 3D-R2N2 layouts, the procedural generator, the preprocessing cache and batches.

mod category;
pub mod synth;

pub use category::Category;
