//! Training: one run driver ([`driver::drive`]: the run folder's rules and the step loop) and
//! the tasks it drives ([`deformnet`], [`retrieval`]), with what they share: checkpoints that
//! resume exactly, the run folder's configuration record and metrics log.

pub mod checkpoint;
pub mod correspondences;
pub mod deformnet;
pub mod deformnet_data;
pub mod driver;
pub mod retrieval;
pub mod run_dir;
pub mod session;
pub mod validate;

pub use checkpoint::{BestMetric, CheckpointStore, LoopState, Restored, RngState};
pub use correspondences::CorrespondenceStore;
pub use driver::{
    RecordKind, RunPolicy, RunReport, Schedule, StepFigures, StepOutcome, TrainTask, ValidationFigures, drive,
};
pub use run_dir::{MetricsLog, MetricsRecord, record_config};
pub use session::{Session, Start};
pub use validate::{CategoryValidation, Validation, validate};
