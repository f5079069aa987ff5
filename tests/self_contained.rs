//! The repository is complete in itself: no source reads the reference data from outside the
//! clone, and every reference file the tests use is in `tests/refdata/` and described there.

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let p = entry.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn no_source_reads_outside_the_repository() {
    // Spelled in pieces so that this file does not match itself.
    let needles = [format!("../{}", "shared"), format!("{}/refdata", "shared")];
    let mut files = Vec::new();
    for dir in ["src", "tests", "benches", "examples"] {
        rust_files(&root().join(dir), &mut files);
    }
    assert!(files.len() > 50, "expected the crate's sources, found {} files", files.len());
    let offenders: Vec<String> = files
        .iter()
        .filter(|p| {
            let text = std::fs::read_to_string(p).unwrap();
            needles.iter().any(|n| text.contains(n.as_str()))
        })
        .map(|p| p.display().to_string())
        .collect();
    assert!(offenders.is_empty(), "these files read outside the repository: {offenders:?}");
}

#[test]
fn every_reference_file_is_described() {
    let dir = root().join("tests/refdata");
    let readme = std::fs::read_to_string(dir.join("README.md")).unwrap();
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != "README.md")
        .collect();
    names.sort();
    assert!(names.len() >= 40, "reference files missing: {names:?}");
    // The README names files by their stem, or by a prefix shared with siblings (`chamfer_1024_x / _y`).
    let undescribed: Vec<&String> = names
        .iter()
        .filter(|n| {
            let stem = n.split('.').next().unwrap();
            let prefix = stem.rsplit_once('_').map_or(stem, |(p, _)| p);
            !(readme.contains(stem) || readme.contains(&format!("{prefix}_*")) || readme.contains(prefix))
        })
        .collect();
    assert!(undescribed.is_empty(), "tests/refdata/README.md does not describe {undescribed:?}");
}
