//! `deformnet train` and `train-retrieval` killed with SIGKILL at random moments and resumed each
//! time: every resume starts from a checkpoint that loads (no torn file is ever read: the resumed
//! process warns of none), and the run ends with exactly the weights of a run that was never
//! killed. Checkpoints are written after every step, so that kills land during checkpoint writes
//! too (a hidden `.partial-*` folder left in `checkpoints/` shows such a kill).

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use burn::tensor::{Device, Tensor, TensorData};
use deformnet::model::DeformNetConfig;
use deformnet::model::inception::InceptionTrunkConfig;
use deformnet::retrieval::Embedder;
use deformnet::train::CheckpointStore;
use deformnet::train::deformnet::load_trained;
use deformnet::train::retrieval::read_run_config;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod common;
use common::{ok, partial_writes, path};

const KILLS: usize = 10;

/// Where the kills of one run landed.
#[derive(Debug, Default)]
struct Kills {
    total: usize,
    during_checkpoint_write: usize,
}

/// The newest complete checkpoint's step (a folder `step-N` with its `state.json`).
fn newest_step(run: &Path) -> Option<u64> {
    CheckpointStore::new(run, 1).ok()?.steps().ok()?.last().copied()
}

fn spawn(args: &[&str], stderr: &Path) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_deformnet"))
        .args(args)
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .stdout(Stdio::null())
        .stderr(File::create(stderr).unwrap())
        .spawn()
        .unwrap()
}

/// Checks one finished or killed process's log: it resumed from no unusable checkpoint.
fn assert_no_torn_checkpoint(log: &Path) {
    let text = std::fs::read_to_string(log).unwrap();
    assert!(!text.contains("unusable"), "{}: {text}", log.display());
}

/// Runs `fresh`, then `resume` again and again, killing each process (SIGKILL) at a random
/// moment once its newest checkpoint has moved on, `KILLS` times; the last resume runs to the
/// end. `check` is called after each kill on the run folder the next process resumes from.
fn run_with_kills(fresh: &[&str], resume: &[&str], run: &Path, logs: &Path, check: impl Fn(&Path)) -> Kills {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut kills = Kills::default();
    for attempt in 0.. {
        assert!(attempt < 4 * KILLS, "the run made no progress between kills: {kills:?}");
        let log = logs.join(format!("attempt-{attempt}.log"));
        let before = newest_step(run);
        let mut child = spawn(if attempt == 0 { fresh } else { resume }, &log);
        let deadline = Instant::now() + Duration::from_secs(300);
        let exited = loop {
            if let Some(status) = child.try_wait().unwrap() {
                break Some(status);
            }
            if newest_step(run) > before && kills.total < KILLS {
                break None;
            }
            assert!(Instant::now() < deadline, "attempt {attempt} hangs");
            std::thread::sleep(Duration::from_millis(2));
        };
        if let Some(status) = exited {
            assert!(status.success(), "{}", std::fs::read_to_string(&log).unwrap());
            assert_no_torn_checkpoint(&log);
            assert_eq!(kills.total, KILLS, "the run ended before it was killed {KILLS} times");
            return kills;
        }
        if attempt % 2 == 1 {
            // Every other kill waits for a checkpoint write to start (its hidden folder to
            // appear): a write lasts milliseconds, too short to hit by chance often.
            while partial_writes(&run.join("checkpoints")).is_empty() && child.try_wait().unwrap().is_none() {
                assert!(Instant::now() < deadline, "attempt {attempt} wrote no checkpoint");
            }
        } else {
            std::thread::sleep(Duration::from_millis(rng.random_range(0..60)));
        }
        child.kill().unwrap();
        child.wait().unwrap();
        kills.total += 1;
        if !partial_writes(&run.join("checkpoints")).is_empty() {
            kills.during_checkpoint_write += 1;
        }
        assert_no_torn_checkpoint(&log);
        check(run);
    }
    unreachable!()
}

fn synthetic_dataset(dir: &Path) -> (PathBuf, PathBuf) {
    let (synth, cache) = (dir.join("synth"), dir.join("cache"));
    ok(&["synth", "--out", path(&synth), "--per-category", "3", "--views", "2", "--categories", "chair,car"]);
    ok(&["prepare", "--synthetic", path(&synth), "--cache", path(&cache), "--points", "128", "--dense-points", "256"]);
    (synth, cache)
}

/// Offsets of a fixed input: equal weights give bit-identical outputs.
fn deformnet_output(run: &Path, step: u64) -> Vec<f32> {
    let device = Device::flex();
    let (model, config, _) = load_trained(run, Some(step), &device).unwrap();
    let (s, g) = (config.model.image_size(), config.model.grid_size);
    let wave = |n: usize| (0..n).map(|i| (i as f32 * 0.37).sin()).collect::<Vec<f32>>();
    let image = Tensor::<4>::from_data(TensorData::new(wave(3 * s * s), [1, 3, s, s]), &device);
    let voxels = Tensor::<5>::from_data(
        TensorData::new(wave(g * g * g).iter().map(|v| (*v > 0.0) as u8 as f32).collect(), [1, 1, g, g, g]),
        &device,
    );
    model.forward(image, voxels).try_into_vec_as::<f32>().unwrap()
}

#[test]
fn killed_deformnet_training_resumes_to_the_uninterrupted_weights() {
    let dir = tempfile::tempdir().unwrap();
    let (synth, cache) = synthetic_dataset(dir.path());
    let tiny = DeformNetConfig::new(InceptionTrunkConfig::small(), 8, vec![4, 8, 8], vec![2, 2, 2], 8, vec![8, 4]);
    let net = dir.path().join("tiny.json");
    deformnet::io::write_json(&net, &tiny, "a network config").unwrap();
    let steps = "40";
    let common = [
        "--synthetic",
        path(&synth),
        "--cache",
        path(&cache),
        "--no-retrieval",
        "--config",
        path(&net),
        "--steps",
        steps,
        "--batch",
        "2",
        "--checkpoint-every",
        "1",
        "--validate-every",
        "0",
        "--seed",
        "3",
    ];
    let (straight, killed) = (dir.path().join("straight"), dir.path().join("killed"));
    ok(&[&["train"][..], &common, &["--out", path(&straight)]].concat());
    let fresh = [&["train"][..], &common, &["--out", path(&killed)]].concat();
    let resume =
        ["train", "--synthetic", path(&synth), "--cache", path(&cache), "--steps", steps, "--resume", path(&killed)];
    let kills = run_with_kills(&fresh, &resume, &killed, dir.path(), |run| {
        let step = newest_step(run).expect("a checkpoint survives every kill");
        load_trained(run, Some(step), &Device::flex()).unwrap();
    });
    assert!(kills.during_checkpoint_write > 0, "no kill landed during a checkpoint write: {kills:?}");
    assert_eq!(deformnet_output(&straight, 40), deformnet_output(&killed, 40));
}

#[test]
fn killed_retrieval_training_resumes_to_the_uninterrupted_weights() {
    let dir = tempfile::tempdir().unwrap();
    let (synth, _) = synthetic_dataset(dir.path());
    let common = [
        "--synthetic",
        path(&synth),
        "--steps",
        "30",
        "--batch-shapes",
        "2",
        "--views-per-shape",
        "2",
        "--checkpoint-every",
        "1",
        "--eval-every",
        "0",
        "--seed",
        "5",
    ];
    let (straight, killed) = (dir.path().join("straight"), dir.path().join("killed"));
    ok(&[&["train-retrieval"][..], &common, &["--out", path(&straight)]].concat());
    let fresh = [&["train-retrieval"][..], &common, &["--out", path(&killed)]].concat();
    let resume = [&["train-retrieval"][..], &common, &["--resume", path(&killed)]].concat();
    let device = Device::flex();
    let kills = run_with_kills(&fresh, &resume, &killed, dir.path(), |run| {
        let step = newest_step(run).expect("a checkpoint survives every kill");
        let config = read_run_config(run).unwrap();
        CheckpointStore::new(run, 2).unwrap().load_model(step, config.net.init(&device)).unwrap();
    });
    assert!(kills.during_checkpoint_write > 0, "no kill landed during a checkpoint write: {kills:?}");
    let view = first_png(&synth);
    let image = deformnet::io::load_image_rgba(&view).unwrap();
    let embed = |run: &Path| Embedder::load(run, &device).unwrap().embed_rgba(std::slice::from_ref(&image)).unwrap();
    assert_eq!(embed(&straight), embed(&killed));
}

fn first_png(dir: &Path) -> PathBuf {
    let mut stack = vec![dir.to_path_buf()];
    let mut found = Vec::new();
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "png") {
                found.push(p);
            }
        }
    }
    found.sort();
    found.into_iter().next().expect("the dataset has renderings")
}
