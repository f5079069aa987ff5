//! Evaluations of trained models.

pub mod retrieval;
