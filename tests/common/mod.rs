//! Running the `deformnet` binary from the integration tests.

use std::path::Path;
use std::process::{Command, Output};

/// `deformnet ARGS...` as a process, its output captured.
pub fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_deformnet"))
        .args(args)
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .unwrap()
}

/// [`run`], which must succeed (else the test fails showing both streams); its stdout.
#[allow(dead_code)] // each test crate compiles this module and uses only part of it
pub fn ok(args: &[&str]) -> String {
    let out = run(args);
    assert!(
        out.status.success(),
        "deformnet {}: {}\n{}",
        args.join(" "),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// A path as the `&str` an argument list takes.
#[allow(dead_code)]
pub fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The eval tests' tiny dataset: chairs and cars (5 each, 2 views), its cache (256 / 1024
/// points), and a 2-step retrieval run with its index.
#[allow(dead_code)]
pub struct TinyData {
    pub synth: std::path::PathBuf,
    pub cache: std::path::PathBuf,
    pub retrieval: std::path::PathBuf,
}

#[allow(dead_code)]
impl TinyData {
    /// Generates, prepares, trains the retrieval run and indexes it under `d`.
    pub fn make(d: &Path) -> Self {
        let (synth, cache, retrieval) = (d.join("synth"), d.join("cache"), d.join("retrieval"));
        let data = ["--synthetic", path(&synth)];
        ok(&["synth", "--out", path(&synth), "--per-category", "5", "--views", "2", "--categories", "chair,car"]);
        ok(&[&["prepare"][..], &data, &["--cache", path(&cache), "--points", "256", "--dense-points", "1024"]]
            .concat());
        ok(&[
            &["train-retrieval"][..],
            &data,
            &["--steps", "2", "--batch-shapes", "2", "--views-per-shape", "2", "--out", path(&retrieval)],
        ]
        .concat());
        ok(&[&["index", "--checkpoint", path(&retrieval)][..], &data].concat());
        TinyData { synth, cache, retrieval }
    }

    /// A 2-step DeformNet run in `run` (validated every step), with `extra` flags.
    pub fn train(&self, run: &Path, extra: &[&str]) {
        let common = [
            "--synthetic",
            path(&self.synth),
            "--cache",
            path(&self.cache),
            "--steps",
            "2",
            "--batch",
            "2",
            "--validate-every",
            "1",
            "--out",
            path(run),
        ];
        ok(&[&["train"][..], &common, extra].concat());
    }
}

/// The hidden `.partial-*` folders under `dir` (writes not yet renamed into place, or left by a
/// killed process); none when `dir` does not exist.
#[allow(dead_code)]
pub fn partial_writes(dir: &Path) -> Vec<String> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Vec::new() };
    entries
        .flatten()
        .filter_map(|e| e.file_name().to_str().map(str::to_string))
        .filter(|n| n.starts_with(deformnet::train::checkpoint::PARTIAL_PREFIX))
        .collect()
}
