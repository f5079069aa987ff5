//! The shipped model bundle end to end: the library and the binary give the same outputs, the
//! backends agree, users' image formats work, and damaged bundles or inputs are clear errors.

use std::path::{Path, PathBuf};

use burn::tensor::Device;
use deformnet::data::Category;
use deformnet::data::synth::{SynthConfig, write_synthetic};
use deformnet::progress::NoProgress;
use deformnet::reconstruct::{BUNDLE_CONFIG_FILE, BUNDLE_WEIGHTS_FILE, ReconstructOptions, Reconstructor};
use image::{Rgba, RgbaImage};

mod common;
use common::run as deformnet;

fn shipped() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models/synth-small")
}

/// One new synthetic chair's first rendering (seed 5: not a training shape).
fn chair_rendering(dir: &Path) -> PathBuf {
    let config =
        SynthConfig { per_category: 1, views: 1, seed: 5, categories: vec![Category::Chair], ..SynthConfig::default() };
    let summary = write_synthetic(dir.join("synth"), &config, &NoProgress).unwrap();
    let root = summary.roots.renderings.unwrap().join(Category::Chair.synset());
    let shape = std::fs::read_dir(&root).unwrap().flatten().next().unwrap().path();
    shape.join("rendering").join("00.png")
}

/// The shipped bundle's files but `leave_out` copied into `dir/bundle`; the template library is
/// linked (it is found relative to the bundle), not copied (20 MB).
fn copy_bundle(dir: &Path, leave_out: &[&str]) -> PathBuf {
    let copy = dir.join("bundle");
    std::fs::create_dir_all(&copy).unwrap();
    for e in std::fs::read_dir(shipped()).unwrap().flatten() {
        if e.file_type().unwrap().is_file() && !leave_out.iter().any(|n| e.file_name() == *n) {
            std::fs::copy(e.path(), copy.join(e.file_name())).unwrap();
        }
    }
    std::os::unix::fs::symlink(shipped().join("templates"), copy.join("templates")).unwrap();
    copy
}

fn max_diff(a: &[[f32; 3]], b: &[[f32; 3]]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).flat_map(|(p, q)| (0..3).map(move |i| (p[i] - q[i]).abs())).fold(0.0, f32::max)
}

#[test]
fn library_binary_and_backends_give_the_same_reconstruction() {
    let dir = tempfile::tempdir().unwrap();
    let image_path = chair_rendering(dir.path());
    let image = deformnet::io::load_image_rgba(&image_path).unwrap();
    let options = ReconstructOptions::default();
    let flex = Reconstructor::load(shipped(), &Device::flex()).unwrap();
    let a = flex.reconstruct(&image, &options).unwrap();
    assert_eq!(a.category, Category::Chair, "a chair's image retrieves chairs");
    let ra = &a.reconstructions[0];
    assert_eq!(ra.points.len(), 1024);
    assert!(max_diff(&ra.points, &ra.template_points) > 1e-3, "the template was deformed");

    #[allow(deprecated)]
    let ndarray = Reconstructor::load(shipped(), &Device::ndarray()).unwrap();
    let b = ndarray.reconstruct(&image, &options).unwrap();
    assert_eq!(b.reconstructions[0].template, ra.template);
    let d = max_diff(&b.reconstructions[0].points, &ra.points);
    assert!(d < 1e-3, "ndarray vs flex: {d}");

    // The binary, a fresh process, writes the same cloud.
    let out = dir.path().join("out");
    let o = deformnet(&[
        "reconstruct",
        "--model",
        shipped().to_str().unwrap(),
        "--image",
        image_path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let written = deformnet::io::read_points(out.join("00").join("points.ply")).unwrap();
    let d = max_diff(written.points(), &ra.points);
    assert!(d < 1e-5, "binary vs library: {d}");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("00").join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["reconstructions"][0]["template"]["id"], ra.template.id.as_str());
    let mesh = deformnet::io::read_mesh(out.join("00").join("mesh.obj")).unwrap();
    assert!(!mesh.triangles().is_empty());
}

#[test]
fn users_image_formats_work_or_fail_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let rendering = deformnet::io::load_image_rgba(chair_rendering(dir.path())).unwrap();
    // The rendering on a plain grey background, no alpha, at several sizes and formats.
    let flat = RgbaImage::from_fn(137, 137, |x, y| {
        let p = rendering.get_pixel(x, y);
        if p[3] < 128 { Rgba([200, 200, 200, 255]) } else { Rgba([p[0], p[1], p[2], 255]) }
    });
    let save = |name: &str, img: image::DynamicImage| {
        let p = dir.path().join(name);
        img.save(&p).unwrap();
        p
    };
    let rgb = image::DynamicImage::ImageRgba8(flat.clone()).to_rgb8();
    let files = [
        save("rgb.png", image::DynamicImage::ImageRgb8(rgb.clone())),
        save("photo.jpg", image::DynamicImage::ImageRgb8(rgb.clone())),
        save("gray.png", image::DynamicImage::ImageLuma8(image::DynamicImage::ImageRgb8(rgb.clone()).to_luma8())),
        save(
            "huge.png",
            image::DynamicImage::ImageRgb8(image::imageops::resize(
                &rgb,
                2400,
                2400,
                image::imageops::FilterType::Nearest,
            )),
        ),
        save(
            "tiny.png",
            image::DynamicImage::ImageRgb8(image::imageops::resize(
                &rgb,
                24,
                24,
                image::imageops::FilterType::Triangle,
            )),
        ),
    ];
    let out = dir.path().join("out");
    let (model, out_s) = (shipped().display().to_string(), out.display().to_string());
    let mut args = vec!["reconstruct", "--model", &model, "--out", &out_s, "--image"];
    let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
    args.extend(names.iter().map(String::as_str));
    let o = deformnet(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in &files {
        let stem = f.file_stem().unwrap().to_str().unwrap();
        let s: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join(stem).join("summary.json")).unwrap()).unwrap();
        assert_eq!(s["mask"], "border-colour", "{stem}");
        assert!(out.join(stem).join("points.ply").is_file(), "{stem}");
    }

    // A corrupt file and a blank image: errors naming the file; nothing written for them.
    let corrupt = dir.path().join("corrupt.png");
    std::fs::write(&corrupt, b"\x89PNG\r\n\x1a\nnot really").unwrap();
    let blank =
        save("blank.png", image::DynamicImage::ImageRgb8(image::RgbImage::from_pixel(50, 50, image::Rgb([9, 9, 9]))));
    for (bad, says) in [(&corrupt, "not a readable image"), (&blank, "no object found")] {
        let o = deformnet(&[
            "reconstruct",
            "--model",
            shipped().to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--image",
            bad.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            !o.status.success() && err.contains(bad.file_name().unwrap().to_str().unwrap()) && err.contains(says),
            "{err}"
        );
        assert!(!out.join(bad.file_stem().unwrap()).exists(), "{err}");
    }
}

#[test]
fn damaged_or_foreign_bundles_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let copy = copy_bundle(dir.path(), &[]);
    assert!(Reconstructor::load(&copy, &Device::flex()).is_ok());

    let weights = copy.join(BUNDLE_WEIGHTS_FILE);
    let bytes = std::fs::read(&weights).unwrap();
    std::fs::write(&weights, &bytes[..bytes.len() / 2]).unwrap();
    let e = Reconstructor::load(&copy, &Device::flex()).err().unwrap().to_string();
    assert!(e.contains(BUNDLE_WEIGHTS_FILE), "{e}");
    std::fs::write(&weights, &bytes).unwrap();

    let config_path = copy.join(BUNDLE_CONFIG_FILE);
    let mut config: serde_json::Value = serde_json::from_slice(&std::fs::read(&config_path).unwrap()).unwrap();
    config["model"]["bottleneck"] = 7.into();
    std::fs::write(&config_path, config.to_string()).unwrap();
    let e = Reconstructor::load(&copy, &Device::flex()).err().unwrap().to_string();
    assert!(e.contains(BUNDLE_WEIGHTS_FILE) && e.contains("for this config"), "{e}");
    config["format_version"] = 99.into();
    std::fs::write(&config_path, config.to_string()).unwrap();
    let e = Reconstructor::load(&copy, &Device::flex()).err().unwrap().to_string();
    assert!(e.contains(BUNDLE_CONFIG_FILE) && e.contains("format 99"), "{e}");
}

/// The same model exported as safetensors loads to the same reconstruction.
#[test]
fn a_safetensors_bundle_reconstructs_the_same() {
    use deformnet::reconstruct::{BUNDLE_SAFETENSORS_FILE, BundleConfig, WeightsFormat};
    let dir = tempfile::tempdir().unwrap();
    let image = deformnet::io::load_image_rgba(chair_rendering(dir.path())).unwrap();
    let copy = copy_bundle(dir.path(), &[BUNDLE_WEIGHTS_FILE]);
    let device = Device::flex();
    let mut config = BundleConfig::read(&shipped()).unwrap();
    let model = config.load_model(&shipped(), &device).unwrap();
    WeightsFormat::Safetensors.save(&model, &copy).unwrap();
    config.weights = WeightsFormat::Safetensors;
    std::fs::write(copy.join(BUNDLE_CONFIG_FILE), serde_json::to_vec(&config).unwrap()).unwrap();
    assert!(copy.join(BUNDLE_SAFETENSORS_FILE).is_file() && !copy.join(BUNDLE_WEIGHTS_FILE).exists());

    let options = ReconstructOptions::default();
    let a = Reconstructor::load(shipped(), &device).unwrap().reconstruct(&image, &options).unwrap();
    let b = Reconstructor::load(&copy, &device).unwrap().reconstruct(&image, &options).unwrap();
    assert_eq!(a.reconstructions[0].template, b.reconstructions[0].template);
    let d = max_diff(&a.reconstructions[0].points, &b.reconstructions[0].points);
    assert!(d < 1e-6, "safetensors vs burnpack: {d}");

    // Weights of another config are refused, naming the file.
    config.model.bottleneck = 7;
    std::fs::write(copy.join(BUNDLE_CONFIG_FILE), serde_json::to_vec(&config).unwrap()).unwrap();
    let e = Reconstructor::load(&copy, &device).err().unwrap().to_string();
    assert!(e.contains(BUNDLE_SAFETENSORS_FILE), "{e}");
}

/// Two processes reconstructing different images of the same name into one folder at once both
/// succeed, and the image's folder holds one process's result whole (its points equal those of
/// that image reconstructed alone), never a mix of the two.
#[test]
fn concurrent_runs_into_one_folder_never_mix_a_result() {
    let dir = tempfile::tempdir().unwrap();
    let chair = chair_rendering(dir.path());
    let car_config =
        SynthConfig { per_category: 1, views: 1, seed: 5, categories: vec![Category::Car], ..SynthConfig::default() };
    let summary = write_synthetic(dir.path().join("cars"), &car_config, &NoProgress).unwrap();
    let root = summary.roots.renderings.unwrap().join(Category::Car.synset());
    let car = std::fs::read_dir(&root).unwrap().flatten().next().unwrap().path().join("rendering").join("00.png");
    // The same file name for both, in two folders.
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    for (d, src) in [(&a, &chair), (&b, &car)] {
        std::fs::create_dir_all(d).unwrap();
        std::fs::copy(src, d.join("shape.png")).unwrap();
    }
    let args = |image: &Path, out: &Path| {
        let model = shipped();
        let (image, out) = (image.to_str().unwrap().to_string(), out.to_str().unwrap().to_string());
        vec![
            "reconstruct".to_string(),
            "--model".into(),
            model.to_str().unwrap().into(),
            "--image".into(),
            image,
            "--out".into(),
            out,
        ]
    };
    let alone: Vec<Vec<u8>> = [&a, &b]
        .iter()
        .map(|d| {
            let out = d.join("alone");
            let o = deformnet(&args(&d.join("shape.png"), &out).iter().map(String::as_str).collect::<Vec<_>>());
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            std::fs::read(out.join("shape").join("points.ply")).unwrap()
        })
        .collect();
    assert_ne!(alone[0], alone[1]);
    let shared = dir.path().join("shared");
    for _ in 0..3 {
        let spawn = |d: &Path| {
            std::process::Command::new(env!("CARGO_BIN_EXE_deformnet"))
                .args(args(&d.join("shape.png"), &shared))
                .env("XDG_RUNTIME_DIR", std::env::temp_dir())
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap()
        };
        let (pa, pb) = (spawn(&a), spawn(&b));
        for p in [pa, pb] {
            let o = p.wait_with_output().unwrap();
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        }
        let folder = shared.join("shape");
        let summary: serde_json::Value =
            serde_json::from_slice(&std::fs::read(folder.join("summary.json")).unwrap()).unwrap();
        let from_a = summary["image"].as_str().unwrap().contains("/a/");
        let points = std::fs::read(folder.join("points.ply")).unwrap();
        assert_eq!(points, alone[if from_a { 0 } else { 1 }], "points.ply is the result summary.json names");
        let leftovers = common::partial_writes(&shared);
        assert!(leftovers.is_empty(), "{leftovers:?}");
    }
}

/// A run whose only image is corrupt fails naming it and writes nothing: no image folder, no
/// hidden partial folder, no summary.
#[test]
fn a_failed_run_leaves_its_output_folder_empty() {
    let dir = tempfile::tempdir().unwrap();
    let corrupt = dir.path().join("broken.png");
    std::fs::write(&corrupt, b"\x89PNG\r\n\x1a\ntruncated").unwrap();
    let out = dir.path().join("out");
    let model = shipped();
    let args = ["reconstruct", "--model", model.to_str().unwrap(), "--image", corrupt.to_str().unwrap()];
    let o = deformnet(&[&args[..], &["--out", out.to_str().unwrap()]].concat());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("broken.png") && err.contains("1 of 1 images failed"), "{err}");
    let left: Vec<_> =
        std::fs::read_dir(&out).map(|d| d.flatten().map(|e| e.file_name()).collect()).unwrap_or_default();
    assert!(left.is_empty(), "{left:?}");
}
