//! Helpers for the unit tests: where the repository's reference data lives.

use std::path::PathBuf;

/// `tests/refdata/NAME`: the independent PyTorch/SciPy reference files copied into the repository
/// (see `tests/refdata/README.md`). Relative to the crate root, so a fresh clone tests on its own.
pub(crate) fn refdata(name: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/refdata")).join(name)
}
