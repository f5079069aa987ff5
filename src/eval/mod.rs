//! Evaluations of trained models: the reconstruction tables and the retrieval figures.

pub mod metrics;
pub mod reconstruction;
pub mod retrieval;

pub use metrics::{PointMetrics, point_metrics};
pub use reconstruction::{
    EvalModels, EvalOptions, EvalResults, Method, ResultRow, evaluate_reconstruction, table_markdown, table_rows,
};
