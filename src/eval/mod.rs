//! Evaluations of trained models: the reconstruction tables and the retrieval figures.

pub mod figures;
pub mod metrics;
pub mod reconstruction;
pub mod retrieval;

pub use metrics::{PointMetrics, point_metrics};
pub use reconstruction::{
    EvalModels, EvalOptions, EvalResults, Method, RANDOM_TEMPLATE, ResultRow, evaluate_reconstruction, paired_cd,
    table_markdown, table_rows,
};
