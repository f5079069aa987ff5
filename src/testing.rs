//! Helpers for the unit tests, in one place: where the repository's reference data lives, copying
//! run folders, and the file readers' fixtures and error checks.

use std::fmt::Debug;
use std::path::{Path, PathBuf};

use crate::Error;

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

/// Writes `bytes` to `dir/name` and returns the path.
pub(crate) fn put(dir: &Path, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// Asserts `r` is an `Error::Format` whose message names `path` and contains every needle.
pub(crate) fn assert_format_err<T: Debug>(r: crate::Result<T>, path: &Path, needles: &[&str]) {
    match r {
        Err(e @ Error::Format { .. }) => {
            let msg = e.to_string();
            assert!(msg.contains(&path.display().to_string()), "error does not name the file: {msg}");
            for n in needles {
                assert!(msg.contains(n), "error lacks `{n}`: {msg}");
            }
        }
        other => panic!("expected a format error naming {}, got {other:?}", path.display()),
    }
}

/// Asserts `r` is an `Error::Io` naming `path` (used for missing files).
pub(crate) fn assert_io_err<T: Debug>(r: crate::Result<T>, path: &Path) {
    match r {
        Err(Error::Io { path: p, source }) => {
            assert_eq!(p, path);
            assert_eq!(source.kind(), std::io::ErrorKind::NotFound);
        }
        other => panic!("expected an I/O error for {}, got {other:?}", path.display()),
    }
}

/// Bitwise equality of coordinates, so `-0.0` and `0.0` are told apart.
pub(crate) fn same_bits(a: &[[f32; 3]], b: &[[f32; 3]]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(p, q)| (0..3).all(|k| p[k].to_bits() == q[k].to_bits()))
}

/// Awkward but finite `f32` values for round-trip tests: tiny, huge, subnormal, negative zero.
pub(crate) fn awkward_points(n: usize, seed: u64) -> Vec<[f32; 3]> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let special = [0.1f32, -0.0, 1e-30, 3.4028235e38, 1e-45, -7.0e-39, 123456.79, std::f32::consts::PI];
    (0..n)
        .map(|i| {
            let mut p: [f32; 3] =
                [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
            if i < special.len() {
                p[i % 3] = special[i];
            }
            p
        })
        .collect()
}

/// A scanned shape with only its key: no mesh, renderings or voxels.
pub(crate) fn bare_record(category: crate::data::Category, id: impl Into<String>) -> crate::data::ShapeRecord {
    crate::data::ShapeRecord {
        key: crate::data::ShapeKey::new(category, id),
        mesh: None,
        mesh_version: crate::data::layout::ShapeNetVersion::V1,
        renderings: None,
        voxels: None,
        problems: vec![],
    }
}
