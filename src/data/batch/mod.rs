//! Training batches: items streamed from the preprocessing cache, templates, the batcher
//! and a prefetching loader.

mod batcher;
mod dataset;
mod image;
mod loader;
mod template;

pub use batcher::{Batcher, ShapeViewBatch, ShapeViewBatcher};
pub use dataset::{DatasetConfig, ShapeViewDataset, ShapeViewItem};
pub use image::{ImageConfig, load_view_image, preprocess_rgba};
pub use loader::{EpochBatches, LoaderConfig, ShapeViewLoader};
pub use template::{Mixture, PairsTable, RandomSameCategory, TemplatePool, TemplateSampler};
