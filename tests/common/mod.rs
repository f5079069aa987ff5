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
