//! Neural networks on burn modules.

pub mod embedding;
pub mod inception;
