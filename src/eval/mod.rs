//! Evaluations of trained models: the reconstruction tables and the retrieval figures.

pub mod dense;
pub mod figures;
pub mod metrics;
pub mod reconstruction;
pub mod retrieval;

pub use dense::{DenseClouds, DenseRow, dense_markdown};
pub use metrics::{DenseMetrics, PointMetrics, dense_metrics, point_metrics};
pub use reconstruction::{
    EvalModels, EvalOptions, EvalResults, Method, RANDOM_TEMPLATE, ResultRow, evaluate_reconstruction, paired_cd,
    table_markdown, table_rows,
};
