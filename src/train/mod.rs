//! Training loops.

pub mod retrieval;
