//! The retrieval commands end to end on a tiny dataset: `train-retrieval` (and `--resume`,
//! `--cache`), `index` (and `--cache`), `retrieve` and `eval-retrieval`. `retrieve`'s ranking is checked against cosines
//! computed here from the index's keys and the image's embedding; bad inputs are clear errors.

use std::path::{Path, PathBuf};

use burn::tensor::Device;
use deformnet::retrieval::{Embedder, RetrievalIndex};

mod common;
use common::{ok, path, run};

/// The JSON object that a command printed last (after any progress lines).
fn last_json(stdout: &str) -> serde_json::Value {
    let start = stdout.find('{').unwrap_or_else(|| panic!("no JSON in {stdout}"));
    serde_json::from_str(&stdout[start..]).unwrap_or_else(|e| panic!("{e}: {stdout}"))
}

fn first_rendering(synth: &Path, synset: &str) -> PathBuf {
    let root = synth.join("ShapeNetRendering").join(synset);
    let mut shapes: Vec<PathBuf> = std::fs::read_dir(root).unwrap().flatten().map(|e| e.path()).collect();
    shapes.sort();
    shapes.last().unwrap().join("rendering").join("00.png")
}

#[test]
fn train_index_retrieve_and_evaluate() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (synth, runs) = (d.join("synth"), d.join("retrieval"));
    let data = ["--synthetic", path(&synth)];
    ok(&["synth", "--out", path(&synth), "--per-category", "5", "--views", "2", "--categories", "chair,car"]);
    let train = |extra: &[&str]| {
        let common = ["--batch-shapes", "2", "--views-per-shape", "2", "--eval-every", "2", "--checkpoint-every", "2"];
        ok(&[&["train-retrieval"][..], &data, &common, extra].concat());
    };
    // A cache missing one train shape: `--cache` trains and indexes without it.
    let cache = d.join("cache");
    ok(&[&["prepare"][..], &data, &["--cache", path(&cache), "--points", "64", "--dense-points", "128"]].concat());
    let car = deformnet::data::Category::Car.synset();
    let mut entries: Vec<PathBuf> = std::fs::read_dir(cache.join(car)).unwrap().flatten().map(|e| e.path()).collect();
    entries.sort();
    let dropped = entries[0].file_stem().unwrap().to_str().unwrap().to_string();
    std::fs::remove_file(&entries[0]).unwrap();
    let with_cache = d.join("retrieval-cached");
    let stdout = ok(&[
        &["train-retrieval"][..],
        &data,
        &["--batch-shapes", "2", "--views-per-shape", "2"],
        &["--steps", "1", "--cache", path(&cache), "--out", path(&with_cache)],
    ]
    .concat());
    assert!(stdout.contains("training on 7 shapes"), "{stdout}");
    ok(&[&["index", "--checkpoint", path(&with_cache), "--cache", path(&cache)][..], &data].concat());
    let cached = RetrievalIndex::load(&with_cache).unwrap();
    assert_eq!(cached.len(), 7, "the 8 train shapes but the one not in the cache");
    assert!(cached.shapes().iter().all(|k| k.id != dropped), "{dropped} is not in the cache");

    train(&["--steps", "3", "--out", path(&runs)]);
    let state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(runs.join("train_state.json")).unwrap()).unwrap();
    assert_eq!(state["step"], 3);
    train(&["--steps", "4", "--resume", path(&runs)]);
    let state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(runs.join("train_state.json")).unwrap()).unwrap();
    assert_eq!(state["step"], 4);

    ok(&[&["index", "--checkpoint", path(&runs)][..], &data].concat());
    let index = RetrievalIndex::load(&runs).unwrap();
    assert_eq!(index.len(), 8, "the train split: 4 of 5 shapes in each of 2 categories");
    assert!(index.shapes().iter().any(|k| k.id == dropped), "{dropped} is a train shape");

    // retrieve: the ranking of cosines between the image's embedding and each key.
    let image = first_rendering(&synth, deformnet::data::Category::Car.synset());
    let out = last_json(&ok(&["retrieve", "--index", path(&runs), "--image", path(&image), "--k", "3"]));
    let hits = out["hits"].as_array().unwrap();
    assert_eq!(hits.len(), 3);
    let embedder = Embedder::load(&runs, &Device::flex()).unwrap();
    let (q, _) = embedder.embed_file(&image).unwrap();
    let norm = |v: &[f32]| v.iter().map(|x| f64::from(*x).powi(2)).sum::<f64>().sqrt();
    let mut cosines: Vec<(f64, String)> = (0..index.len())
        .map(|i| {
            let k = index.key(i);
            let dot: f64 = k.iter().zip(&q).map(|(a, b)| f64::from(*a) * f64::from(*b)).sum();
            (dot / (norm(k) * norm(&q)), index.shapes()[i].id.clone())
        })
        .collect();
    cosines.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (hit, (cos, id)) in hits.iter().zip(&cosines) {
        assert_eq!(hit["id"].as_str().unwrap(), id);
        let distance = hit["distance"].as_f64().unwrap();
        assert!((distance - (2.0 - 2.0 * cos).max(0.0).sqrt()).abs() < 1e-4, "{hit} vs cosine {cos}");
    }
    let cars =
        last_json(&ok(&["retrieve", "--index", path(&runs), "--image", path(&image), "--category", "car", "--k", "5"]));
    let cars = cars["hits"].as_array().unwrap();
    assert_eq!(cars.len(), 4, "only the 4 cars of the index");
    assert!(cars.iter().all(|h| h["category"] == "car"));

    let report =
        last_json(&ok(&[&["eval-retrieval", "--index", path(&runs)][..], &data, &["--look-views", "1"]].concat()));
    let r = &report["report"];
    assert_eq!((r["test_shapes"].as_u64(), r["other_look_views"].as_u64()), (Some(2), Some(2)));
    for field in [
        "category_accuracy_top1",
        "category_accuracy_majority5",
        "other_look_accuracy_top1",
        "other_look_checker_top1",
        "other_look_gradient_top1",
        "self_recall_at_1",
        "self_recall_at_5",
    ] {
        let v = r[field].as_f64().unwrap_or_else(|| panic!("{field}: {r}"));
        assert!((0.0..=1.0).contains(&v), "{field} = {v}");
    }
    let ratio = r["chamfer_ratio"].as_f64().unwrap();
    let want = r["chamfer_retrieved"].as_f64().unwrap() / r["chamfer_random"].as_f64().unwrap();
    assert!(ratio.is_finite() && (ratio - want).abs() < 1e-5, "{r}");
    assert!(report["speed"]["top5_query_20000_shapes_ms"].as_f64().unwrap() > 0.0);

    // A missing image and an index of another network are errors that name the file.
    let missing = d.join("nope.png");
    let out = run(&["retrieve", "--index", path(&runs), "--image", path(&missing)]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("nope.png"), "{stderr}");
    let meta = RetrievalIndex::meta_path(&runs);
    let text = std::fs::read_to_string(&meta).unwrap().replacen("\"dim\": 128", "\"dim\": 64", 1);
    std::fs::write(&meta, text).unwrap();
    let out = run(&["retrieve", "--index", path(&runs), "--image", path(&image)]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("retrieval_index.json"), "{stderr}");
}
