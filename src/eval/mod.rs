//! Evaluations of trained models: the reconstruction tables and the retrieval figures.
//!
//! [`run_evaluation`] runs a whole [`EvalPlan`] (the trained runs, the dataset's test split)
//! and returns the [`EvalReport`] that [`EvalReport::write`] turns into `results.json`,
//! `report.md` and the figures; [`evaluate_reconstruction`] is its measuring part on models
//! already loaded.

pub mod dense;
pub mod experiment;
pub mod figures;
pub mod metrics;
pub mod reconstruction;
pub mod report;
pub mod results;
pub mod retrieval;
pub mod tables;

pub use dense::{DenseClouds, DenseRow, dense_markdown};
pub use experiment::{EvalPlan, NamedRun, run_evaluation};
pub use metrics::{DenseMetrics, PointMetrics, dense_metrics, point_metrics};
pub use reconstruction::{EvalModels, EvalOptions, EvalResults, evaluate_reconstruction};
pub use report::{EvalReport, ResultsFile, RunHeader};
pub use results::{ItemResult, Method, ResultRow, RowCategory, Table};
pub use tables::{paired_cd, table_markdown, table_rows};
