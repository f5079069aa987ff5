//! Helpers for the unit tests: where the repository's reference data lives, copying run folders.

use std::path::{Path, PathBuf};

/// `tests/refdata/NAME`: the independent PyTorch/SciPy reference files copied into the repository
/// (see `tests/refdata/README.md`). Relative to the crate root, so a fresh clone tests on its own.
pub(crate) fn refdata(name: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/refdata")).join(name)
}

/// Copies the folder `from` (files and subfolders) to `to`, creating it.
pub(crate) fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target)
        } else {
            std::fs::copy(e.path(), target).map(|_| ()).unwrap()
        }
    }
}
