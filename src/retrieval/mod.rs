//! Image-based template retrieval (DeformNet section 3.1): metric-learning losses, the
//! embedding of images, the shape index and the retrieval template sampler.

pub mod augment;
mod embed;
mod index;
mod look;
mod loss;
mod recall;
mod sampler;
mod views;

pub use embed::{EMBEDDING_CONFIG_FILE, EMBEDDING_WEIGHTS_FILE, Embedder, image_config};
pub use index::{Hit, INDEX_KEYS_FILE, INDEX_META_FILE, RetrievalIndex, Retrieved, Search};
pub use look::{OtherLookBackdrop, render_other_look, render_other_look_on};
pub use loss::{MetricLoss, pairwise_distances};
pub use recall::split_view_recall;
pub use sampler::{RETRIEVAL_CANDIDATES, RetrievalSampler};
pub use views::{ViewSelection, ViewSet};
