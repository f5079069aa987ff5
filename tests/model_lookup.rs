//! The binary from a folder that is not the repository: it finds the shipped model on its own,
//! says where it looked when there is none, installs a bundle for the user, and a CPU run does
//! not wake the GPU driver.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use deformnet::data::Category;
use deformnet::data::synth::{SynthConfig, write_synthetic};
use deformnet::progress::NoProgress;
use deformnet::reconstruct::{MODEL_ENV_VAR, SHIPPED_MODEL_NAME};
use deformnet::render::label::HEADER_BAND_PX;

/// `deformnet ARGS` run in `cwd` with a clean environment for the lookup: no `DEFORMNET_MODEL`,
/// the user data folder under `home` (empty unless a test fills it), no `XDG_RUNTIME_DIR` (the
/// variable Mesa's Vulkan driver complains about when it is probed without one).
fn deformnet_in(cwd: &Path, home: &Path, args: &[&str], extra_env: &[(&str, &Path)]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_deformnet"));
    cmd.current_dir(cwd)
        .args(args)
        .env_remove(MODEL_ENV_VAR)
        .env_remove("XDG_RUNTIME_DIR")
        .env_remove("XDG_DATA_HOME")
        .env("HOME", home);
    for (k, v) in extra_env {
        cmd.env(k, v);
    }
    cmd.output().unwrap()
}

fn text(out: &Output) -> (String, String) {
    (String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// One new synthetic chair's first rendering.
fn chair_rendering(dir: &Path) -> PathBuf {
    let config =
        SynthConfig { per_category: 1, views: 1, seed: 7, categories: vec![Category::Chair], ..SynthConfig::default() };
    let summary = write_synthetic(dir.join("synth"), &config, &NoProgress).unwrap();
    let root = summary.roots.renderings.unwrap().join(Category::Chair.synset());
    let shape = std::fs::read_dir(&root).unwrap().flatten().next().unwrap().path();
    shape.join("rendering").join("00.png")
}

/// From an empty folder, `reconstruct` on the flex backend finds the source tree's bundle,
/// writes every output with a labelled preview, and never loads a GPU driver: nothing from Mesa
/// about `XDG_RUNTIME_DIR` and, under glibc's loader trace (`LD_DEBUG=libs`, which lists every
/// library looked for, installed or not), no Vulkan or EGL library looked for.
#[test]
fn reconstruct_runs_from_an_empty_folder_without_probing_the_gpu() {
    let dir = tempfile::tempdir().unwrap();
    let image = chair_rendering(dir.path());
    let (cwd, home) = (dir.path().join("empty"), dir.path().join("home"));
    std::fs::create_dir_all(&cwd).unwrap();
    std::fs::create_dir_all(&home).unwrap();
    let args = ["--backend", "flex", "reconstruct", "--image", image.to_str().unwrap(), "--out", "o"];
    let trace = [("LD_DEBUG", Path::new("libs"))];
    let out = deformnet_in(&cwd, &home, &args, if cfg!(target_env = "gnu") { &trace } else { &[] });
    let (stdout, stderr) = text(&out);
    assert!(out.status.success(), "{stdout}\n{stderr}");
    assert!(!stderr.contains("XDG_RUNTIME_DIR"), "a CPU run probed the GPU driver: {stderr}");
    for gpu_library in ["libvulkan", "libEGL"] {
        let line = stderr.lines().find(|l| l.contains(gpu_library));
        assert!(line.is_none(), "a CPU run looked for {gpu_library}: {line:?}");
    }
    let folder = cwd.join("o").join("00");
    for f in ["points.ply", "mesh.obj", "preview.png", "summary.json"] {
        assert!(folder.join(f).is_file(), "{f} missing in {}", folder.display());
    }
    assert_eq!(image::image_dimensions(folder.join("preview.png")).unwrap(), (768, 256 + HEADER_BAND_PX));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(cwd.join("o").join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["model_source"], "source-tree");
    let expected = Path::new(env!("CARGO_MANIFEST_DIR")).join("models").join(SHIPPED_MODEL_NAME);
    assert_eq!(summary["model"], expected.display().to_string());
}

/// A `DEFORMNET_MODEL` naming no bundle fails with the place and the fixes, before any work.
#[test]
fn a_missing_model_says_where_it_looked_and_how_to_fix_it() {
    let dir = tempfile::tempdir().unwrap();
    let nowhere = dir.path().join("no-bundle-here");
    let out = deformnet_in(dir.path(), dir.path(), &["demo", "--out", "o"], &[(MODEL_ENV_VAR, &nowhere)]);
    let (_, stderr) = text(&out);
    assert!(!out.status.success());
    for needle in [nowhere.to_str().unwrap(), MODEL_ENV_VAR, "--model", "deformnet model install"] {
        assert!(stderr.contains(needle), "{needle:?} not in: {stderr}");
    }
    assert!(!dir.path().join("o").exists(), "nothing is written without a model");
}

/// `model install` fills the user data folder (`XDG_DATA_HOME`), `model where` lists it, and
/// `--model NAME` picks an installed bundle from any folder.
#[test]
fn an_installed_model_is_found_by_name_and_listed() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let env = [("XDG_DATA_HOME", data.as_path())];
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("models").join(SHIPPED_MODEL_NAME);
    let install = ["model", "install", "--from", shipped.to_str().unwrap(), "--name", "mine"];
    let out = deformnet_in(dir.path(), dir.path(), &install, &env);
    assert!(out.status.success(), "{:?}", text(&out));
    let installed = data.join("deformnet/models/mine");
    assert!(installed.join("deformnet.json").is_file() && installed.join("templates").is_dir());
    let again = deformnet_in(dir.path(), dir.path(), &install, &env);
    assert!(!again.status.success() && text(&again).1.contains("--replace"), "{:?}", text(&again));

    let out = deformnet_in(dir.path(), dir.path(), &["model", "where"], &env);
    let (stdout, _) = text(&out);
    assert!(out.status.success());
    assert!(stdout.contains(&data.join("deformnet/models").join(SHIPPED_MODEL_NAME).display().to_string()), "{stdout}");
    assert!(stdout.contains(&format!("default model: {}", shipped.display())), "{stdout}");

    let image = chair_rendering(dir.path());
    let args = ["reconstruct", "--model", "mine", "--image", image.to_str().unwrap(), "--out", "o"];
    let out = deformnet_in(dir.path(), dir.path(), &args, &env);
    assert!(out.status.success(), "{:?}", text(&out));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("o/summary.json")).unwrap()).unwrap();
    assert_eq!(summary["model"], installed.display().to_string());
    assert_eq!(summary["model_source"], "user-data");
}

/// The demo from an empty folder: it reads nothing but the bundle (the fonts are embedded, the
/// dataset is generated under `--out`), and its contact sheet is one labelled row per shape.
#[test]
fn the_demo_runs_from_an_empty_folder() {
    let dir = tempfile::tempdir().unwrap();
    let out = deformnet_in(dir.path(), dir.path(), &["demo", "--per-category", "1", "--out", "o"], &[]);
    assert!(out.status.success(), "{:?}", text(&out));
    let o = dir.path().join("o");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(o.join("summary.json")).unwrap()).unwrap();
    let rows = summary["images"].as_array().unwrap().len() as u32;
    assert_eq!(rows, 5, "one shape of each built-in category");
    assert_eq!(image::image_dimensions(o.join("contact_sheet.png")).unwrap(), (768, rows * 256 + HEADER_BAND_PX));
}

/// `retrieve` without `--index` queries the default model's bundle (which holds the index and
/// the embedding network): from an empty folder its answer equals that of `--index` naming the
/// source tree's bundle.
#[test]
fn retrieve_defaults_to_the_model_bundle() {
    let dir = tempfile::tempdir().unwrap();
    let image = chair_rendering(dir.path());
    let empty = dir.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let image = image.to_str().unwrap();
    let bundle = Path::new(env!("CARGO_MANIFEST_DIR")).join("models").join(SHIPPED_MODEL_NAME);
    let json = |args: &[&str]| {
        let out = deformnet_in(&empty, dir.path(), args, &[]);
        let (stdout, stderr) = text(&out);
        assert!(out.status.success(), "{stderr}");
        let mut v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
        v.as_object_mut().unwrap().remove("timing_ms");
        v
    };
    let by_default = json(&["retrieve", "--image", image, "--k", "3"]);
    let named = json(&["retrieve", "--index", bundle.to_str().unwrap(), "--image", image, "--k", "3"]);
    assert_eq!(by_default["hits"].as_array().unwrap().len(), 3);
    assert_eq!(by_default["hits"], named["hits"]);
}

/// A `DEFORMNET_KERNELS` value the kernels do not know stops the command before it runs, with
/// the choices in the message (the kernels alone would only warn and take the default).
#[test]
fn an_unknown_kernel_choice_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = deformnet_in(dir.path(), dir.path(), &["info"], &[("DEFORMNET_KERNELS", Path::new("avx-512"))]);
    let (_, stderr) = text(&out);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("avx-512") && stderr.contains("auto") && stderr.contains("avx2"), "{stderr}");
    let ok = deformnet_in(dir.path(), dir.path(), &["model", "where"], &[("DEFORMNET_KERNELS", Path::new("avx2"))]);
    assert!(ok.status.success(), "{}", text(&ok).1);
}
