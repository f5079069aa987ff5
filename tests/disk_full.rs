//! A checkpoint written to a full disk fails with an error that names the file and the cause,
//! and leaves the previous checkpoint loadable and no half-written folder behind. The disk is a
//! 1 MiB tmpfs the test mounts, so the test needs root (CI runs as root); without it the test
//! says so on stderr and checks nothing else.

use std::path::{Path, PathBuf};
use std::process::Command;

use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::optim::AdamConfig;
use burn::tensor::Device;
use deformnet::Error;
use deformnet::train::{CheckpointStore, LoopState, RngState};
use rand::SeedableRng;

mod common;

/// A tmpfs mounted on a fresh folder for the guard's lifetime.
struct Tmpfs {
    dir: tempfile::TempDir,
}

impl Tmpfs {
    fn mount(size: &str) -> Option<Tmpfs> {
        let dir = tempfile::tempdir().ok()?;
        let status = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(dir.path())
            .stderr(std::process::Stdio::null())
            .status()
            .ok()?;
        status.success().then_some(Tmpfs { dir })
    }

    fn path(&self) -> &Path {
        self.dir.path()
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(self.dir.path()).status();
    }
}

fn state(step: u64) -> LoopState {
    let rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    LoopState { step, rng: RngState::capture(&rng), data_position: 0, best: None }
}

fn weights(model: &Linear) -> Vec<f32> {
    model.weight.val().try_into_vec_as::<f32>().unwrap()
}

/// Fills the file system of `dir` but for about `leave` bytes.
fn fill(dir: &Path, leave: u64) -> PathBuf {
    let filler = dir.join("filler");
    let free = fs_free_bytes(dir);
    let size = free.saturating_sub(leave);
    std::fs::write(&filler, vec![0u8; size as usize]).unwrap();
    filler
}

fn fs_free_bytes(dir: &Path) -> u64 {
    let out = Command::new("df").args(["--output=avail", "-B1"]).arg(dir).output().unwrap();
    String::from_utf8(out.stdout).unwrap().lines().nth(1).unwrap().trim().parse().unwrap()
}

#[test]
fn a_checkpoint_on_a_full_disk_fails_clearly_and_keeps_the_previous_one() {
    let Some(disk) = Tmpfs::mount("1m") else {
        eprintln!("disk_full: not run: mounting a tmpfs needs root");
        return;
    };
    let device = Device::flex();
    // 200 x 200 f32 weights: 160 KB a checkpoint.
    let model = LinearConfig::new(200, 200).init(&device);
    let optimizer = AdamConfig::new().init();
    let run = disk.path().join("run");
    let store = CheckpointStore::new(&run, 3).unwrap();
    store.save(&model, &optimizer, None, &state(1)).unwrap();

    fill(disk.path(), 40_000);
    let other = LinearConfig::new(200, 200).init(&device);
    let e = store.save(&other, &optimizer, None, &state(2)).unwrap_err();
    let message = e.to_string();
    assert!(matches!(e, Error::Format { .. } | Error::Io { .. }), "{message}");
    assert!(message.contains(disk.path().to_str().unwrap()), "the error names the file: {message}");
    assert!(message.to_lowercase().contains("no space"), "the error says why: {message}");

    assert_eq!(store.steps().unwrap(), [1], "the failed write left no checkpoint");
    let leftovers = common::partial_writes(store.dir());
    assert!(leftovers.is_empty(), "no half-written folder is left: {leftovers:?}");
    let loaded = store.load_model(1, LinearConfig::new(200, 200).init(&device)).unwrap();
    assert_eq!(weights(&loaded), weights(&model.valid()), "the previous checkpoint is intact");
}
