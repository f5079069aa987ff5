//! Training infrastructure shared by the training loops: checkpoints that resume exactly, the run
//! folder's configuration record and metrics log.

pub mod checkpoint;
pub mod retrieval;
pub mod run_dir;

pub use checkpoint::{BestMetric, CheckpointStore, LoopState, Restored, RngState};
pub use run_dir::{MetricsLog, record_config};
