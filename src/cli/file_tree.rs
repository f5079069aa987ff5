//! Running a per-file tool over one file or a folder tree, with a progress bar.

use std::path::{Path, PathBuf};

use deformnet::progress::Progress;
use deformnet::{Error, Result};
use rayon::prelude::*;

use super::progress::Bar;

/// Mesh files found under `root`, sorted, recursing into sub-folders (ShapeNet trees are nested).
fn find_inputs(root: &Path, extensions: &[&str]) -> Result<Vec<PathBuf>> {
    let mut found = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).map_err(|e| Error::io(&dir, e))? {
            let path = entry.map_err(|e| Error::io(&dir, e))?.path();
            if path.is_dir() {
                stack.push(path);
            } else if path
                .extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| extensions.iter().any(|x| x.eq_ignore_ascii_case(e)))
            {
                found.push(path);
            }
        }
    }
    found.sort();
    Ok(found)
}

/// Applies `job(input, output)` to `input`, or, when `input` is a folder, to every file with
/// one of `extensions` below it, writing to the same relative path under `out` with extension
/// `out_ext`. In folder mode a failing file is reported and the rest go on; the call fails
/// at the end if any file failed.
pub fn for_each_input(
    input: &Path,
    out: &Path,
    extensions: &[&str],
    out_ext: &str,
    label: &str,
    job: impl Fn(&Path, &Path) -> Result<()> + Sync,
) -> Result<()> {
    if !input.exists() {
        return Err(Error::io(input, std::io::Error::new(std::io::ErrorKind::NotFound, "no such file or folder")));
    }
    if !input.is_dir() {
        return job(input, out);
    }
    let inputs = find_inputs(input, extensions)?;
    if inputs.is_empty() {
        return Err(Error::format(input, format!("no {} files in this folder", extensions.join("/"))));
    }
    let bar = Bar::new();
    bar.start(label, inputs.len() as u64);
    let failures: Vec<String> = inputs
        .par_iter()
        .filter_map(|file| {
            let rel = file.strip_prefix(input).unwrap_or(file);
            let target = out.join(rel).with_extension(out_ext);
            let r = job(file, &target);
            bar.advance(1);
            r.err().map(|e| {
                bar.warn(&e.to_string());
                e.to_string()
            })
        })
        .collect();
    bar.finish();
    eprintln!("{label}: {} of {} files done, {} failed", inputs.len() - failures.len(), inputs.len(), failures.len());
    if failures.is_empty() {
        Ok(())
    } else {
        Err(Error::InvalidArgument(format!("{} file(s) failed; first: {}", failures.len(), failures[0])))
    }
}
