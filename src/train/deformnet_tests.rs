use std::sync::Arc;

use burn::tensor::Distribution;

use super::*;
use crate::data::batch::{DatasetConfig, ImageConfig, RandomSameCategory, TemplatePool};
use crate::data::cache::{ExistingFiles, PrepareConfig, ShapeCache, prepare_cache};
use crate::data::synth::{SynthConfig, write_synthetic};
use crate::data::{Category, IndexOptions, ShapeIndex, Split, Subset};
use crate::model::inception::InceptionTrunkConfig;
use crate::ops::host::read_vec;
use crate::progress::NoProgress;
use crate::testing::copy_dir;
use crate::train::Start;

/// A network small enough to train in a test.
fn tiny() -> DeformNetConfig {
    DeformNetConfig::new(InceptionTrunkConfig::small(), 8, vec![4, 8, 8], vec![2, 2, 2], 8, vec![8, 4])
}

/// A synthetic dataset of chairs and cars (4 each, 2 views), its cache with 128 points per
/// shape, and datasets of the train and test splits with random same-category templates.
struct Fixture {
    _dir: tempfile::TempDir,
    data: TrainData,
}

fn fixture() -> Fixture {
    let dir = tempfile::tempdir().unwrap();
    let synth = SynthConfig {
        per_category: 4,
        views: 2,
        categories: vec![Category::Chair, Category::Car],
        ..SynthConfig::default()
    };
    let summary = write_synthetic(dir.path().join("synth"), &synth, &NoProgress).unwrap();
    let index = ShapeIndex::scan(&summary.roots, &IndexOptions::default(), &NoProgress).unwrap();
    let prepare = PrepareConfig { sparse_points: 128, dense_points: 256, ..PrepareConfig::default() };
    let cache = ShapeCache::create(dir.path().join("cache"), &prepare, ExistingFiles::Reuse).unwrap();
    prepare_cache(&index, &cache, ExistingFiles::Reuse, &NoProgress).unwrap();
    let split = Split::r2n2(&index, 0.75).unwrap();
    let train = split.select(&index, Subset::Train);
    let (pool, _) = TemplatePool::cached(&train, &cache);
    let config =
        DatasetConfig { image: ImageConfig { size: 64, ..ImageConfig::default() }, dense_targets: false, seed: 3 };
    let dataset = |records: &[&crate::data::ShapeRecord]| {
        let sampler = Box::new(RandomSameCategory { seed: 1 });
        let (d, skipped) =
            ShapeViewDataset::new(records, cache.clone(), pool.clone(), sampler, config, Arc::new(NoProgress)).unwrap();
        assert!(skipped.is_empty(), "{skipped:?}");
        Arc::new(d)
    };
    let train_set = dataset(&train);
    let validation = dataset(&split.select(&index, Subset::Test));
    Fixture { _dir: dir, data: TrainData { train: train_set, validation: Some(validation), correspondences: None } }
}

fn config() -> DeformTrainConfig {
    let mut c = DeformTrainConfig::paper(tiny(), TemplateChoice::RandomSameCategory, 8);
    c.batch_size = 2;
    c.decay_step = 4; // the rate drops inside the resumed part
    c.log_every = 2;
    c.validate_every = 4;
    c.checkpoint_every = 0;
    c
}

/// [`train_deformnet`] on flex alone, without progress reports.
fn train_on_flex(
    data: &TrainData,
    config: &DeformTrainConfig,
    total_steps: u64,
    run: &std::path::Path,
    session: Session,
) -> Result<TrainReport> {
    train_deformnet(data, config, total_steps, run, session, &[Device::flex()], &NoProgress)
}

fn weights(model: &DeformNet) -> Vec<f32> {
    let mut w: Vec<f32> = read_vec("test", model.head.conv.weight.val()).unwrap();
    w.extend(read_vec::<f32, 2, _>("test", model.image_fc.weight.val()).unwrap());
    w
}

#[test]
fn paper_regularizer_scales_lambda_to_mean_reductions() {
    let r = paper_regularizer(1024, 4);
    assert!((r.l1_weight - 0.05 * 192.0 / 1024.0).abs() < 1e-12, "{r:?}");
    assert!((r.smoothness_weight - 0.05 * 144.0 / 1024.0).abs() < 1e-12, "{r:?}");
}

/// A run resumed from its step-5 checkpoint ends where the run that never stopped ends (the
/// rate drops at step 4, an epoch ends every 3 steps, a validation runs at step 4). The resumed
/// copy starts from the checkpoint alone, so the comparison does not depend on the seeded
/// initialization (other tests seed the same global generator in parallel).
#[test]
fn a_resumed_run_equals_one_that_never_stopped() {
    let f = fixture();
    let device = Device::flex();
    let mut c = config();
    c.checkpoint_every = 5;
    let straight = tempfile::tempdir().unwrap();
    let r = train_on_flex(&f.data, &c, 8, straight.path(), Session::to_end(Start::Fresh)).unwrap();
    assert_eq!((r.step, r.skipped_steps), (8, 0));
    let v = r.last_validation.expect("validated at the end");
    assert_eq!(v.items, f.data.validation.as_ref().unwrap().len());
    assert!(v.chamfer.is_finite() && v.template_chamfer > 0.0, "{v:?}");
    let (a, _, step) = load_trained(straight.path(), Some(8), &device).unwrap();
    assert_eq!(step, 8);
    assert_ne!(weights(&c.model.init(&device).unwrap()), weights(&a), "training moved the weights");

    let resumed = tempfile::tempdir().unwrap();
    std::fs::copy(straight.path().join("config.json"), resumed.path().join("config.json")).unwrap();
    std::fs::copy(straight.path().join("metrics.jsonl"), resumed.path().join("metrics.jsonl")).unwrap();
    let ck = |run: &std::path::Path| run.join("checkpoints").join("step-00000005");
    copy_dir(&ck(straight.path()), &ck(resumed.path()));
    let again = train_on_flex(&f.data, &c, 8, resumed.path(), Session::to_end(Start::Fresh)).unwrap_err().to_string();
    assert!(again.contains("already holds a training run"), "{again}");
    let r = train_on_flex(&f.data, &c, 8, resumed.path(), Session::to_end(Start::Resume)).unwrap();
    assert_eq!(r.step, 8);
    let (b, _, _) = load_trained(resumed.path(), Some(8), &device).unwrap();
    let (wa, wb) = (weights(&a), weights(&b));
    let worst = wa.iter().zip(&wb).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
    assert!(worst < 1e-6, "resumed weights differ by {worst}");

    // The log tells one story: the straight run's lines after step 5 were dropped and rewritten.
    let log = std::fs::read_to_string(resumed.path().join("metrics.jsonl")).unwrap();
    let rows: Vec<serde_json::Value> = log.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let steps = |kind: &str| -> Vec<u64> {
        rows.iter().filter(|r| r["kind"] == kind).map(|r| r["step"].as_u64().unwrap()).collect()
    };
    assert_eq!(steps("train"), [2, 4, 6, 8]);
    assert_eq!(steps("validation"), [4, 8]);

    // A call that stops early leaves a checkpoint at its last step.
    let short = tempfile::tempdir().unwrap();
    let first = Session { start: Start::Fresh, max_steps: Some(3), max_seconds: None };
    assert_eq!(train_on_flex(&f.data, &c, 8, short.path(), first).unwrap().step, 3);
    assert_eq!(CheckpointStore::new(short.path(), 1).unwrap().steps().unwrap(), [3]);

    // Resuming with another network names the difference.
    let mut other = c.clone();
    other.model.bottleneck = 6;
    let e = train_on_flex(&f.data, &other, 9, short.path(), Session::to_end(Start::Resume)).unwrap_err().to_string();
    assert!(e.contains("model.bottleneck: 8 vs 6"), "{e}");
}

/// A few hundred steps on one fixed batch bring the Chamfer loss below a quarter of its start.
/// The targets are the templates moved by a known lattice deformation, so that a perfect
/// answer exists (a synthetic chair's legs are not an FFD of another chair's).
#[test]
fn overfitting_one_batch_lowers_the_chamfer_below_a_quarter() {
    let f = fixture();
    let device = Device::flex().autodiff();
    let mut c = config();
    c.learning_rate = 5e-3;
    let loader = ShapeViewLoader::new(
        Arc::clone(&f.data.train),
        LoaderConfig { batch_size: 4, shuffle: false, seed: 0, drop_last: false, prefetch: 1 },
    )
    .unwrap();
    let mut batch = loader.epoch(0, &device).next().unwrap().unwrap();
    let inner = device.clone().inner();
    let truth = crate::backend::init_seeded(&inner, 1, || {
        Tensor::<5>::random([4, 4, 4, 4, 3], Distribution::Uniform(-0.08, 0.08), &inner)
    });
    let moved = ffd_displace_grid(batch.template_points.clone().inner(), batch.template_basis.clone().inner(), truth);
    batch.target_points = Tensor::from_inner(moved.unwrap());
    let mut model = crate::backend::init_seeded(&device, 0, || c.model.init(&device)).unwrap();
    let mut optimizer = c.optimizer();
    let mut curve = Vec::new();
    for step in 0..200 {
        let loss = step_loss(&model, batch.clone(), None, &c.training_loss().unwrap()).unwrap();
        if step % 50 == 0 {
            curve.push(read_scalar("test", loss.chamfer.clone()).unwrap());
        }
        let grads = GradientsParams::from_grads(loss.total.backward(), &model);
        model = optimizer.step(c.learning_rate, model, grads);
    }
    let end =
        read_scalar("test", step_loss(&model, batch, None, &c.training_loss().unwrap()).unwrap().chamfer).unwrap();
    assert!(end < 0.25 * curve[0], "chamfer every 50 steps {curve:?}, then {end}");
}

/// The EMD loss refuses to start without a store, then trains on matchings it solves once per
/// (template, target) pair and writes into the store; the log carries the EMD term beside the
/// Chamfer distance it no longer trains on.
#[test]
fn the_emd_loss_trains_on_matchings_it_stores() {
    let mut f = fixture();
    let mut c = config();
    c.loss = PointLoss::EmdCorrespondence;
    let run = tempfile::tempdir().unwrap();
    let session = || Session { start: Start::Fresh, max_steps: Some(2), max_seconds: None };
    let e = train_on_flex(&f.data, &c, 8, run.path(), session()).unwrap_err().to_string();
    assert!(e.contains("correspondence store"), "{e}");

    let store_dir = tempfile::tempdir().unwrap();
    f.data.correspondences = Some(CorrespondenceStore::new(store_dir.path()));
    let run = tempfile::tempdir().unwrap();
    c.log_every = 1;
    let r = train_on_flex(&f.data, &c, 8, run.path(), session()).unwrap();
    assert_eq!(r.step, 2);
    let files = walk(store_dir.path());
    assert_eq!(files, 4, "2 steps of 2 different targets solve 4 matchings");
    let log = std::fs::read_to_string(run.path().join("metrics.jsonl")).unwrap();
    let first: serde_json::Value = serde_json::from_str(log.lines().next().unwrap()).unwrap();
    let (emd, chamfer) = (first["emd"].as_f64().unwrap(), first["chamfer"].as_f64().unwrap());
    assert!(emd > 0.0 && chamfer > 0.0 && emd.is_finite(), "{first}");
    // The loss trained on is the EMD term plus the regularizers, not the Chamfer distance.
    let (l1, smooth) = (first["l1"].as_f64().unwrap(), first["smoothness"].as_f64().unwrap());
    let want = emd + c.regularizer.l1_weight * l1 + c.regularizer.smoothness_weight * smooth;
    let loss = first["loss"].as_f64().unwrap();
    assert!((loss - want).abs() < 1e-5 * want, "loss {loss} vs emd + regularizers {want}");
    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.path().join("config.json")).unwrap()).unwrap();
    assert_eq!(config["loss"], "EmdCorrespondence");
}

fn walk(dir: &std::path::Path) -> usize {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| if e.file_type().unwrap().is_dir() { walk(&e.path()) } else { 1 })
        .sum()
}

/// One data-parallel step over two devices (flex twice: the same device, which burn allows)
/// equals the one-device step on the whole batch. The trunk uses group normalization, so each
/// image's features do not depend on which other images share its piece of the batch. Both
/// continue from one step-1 checkpoint, so the comparison does not depend on the seeded
/// initialization (other tests draw from the same global generator in parallel).
#[test]
fn a_step_split_over_two_devices_equals_the_whole_batch_step() {
    let f = fixture();
    let device = Device::flex();
    let mut c = config();
    c.model.image.group_norm = Some(4);
    c.validate_every = 0;
    let first = tempfile::tempdir().unwrap();
    let one_step = |start| Session { start, max_steps: Some(1), max_seconds: None };
    train_on_flex(&f.data, &c, 8, first.path(), one_step(Start::Fresh)).unwrap();
    let from_step_1 = || {
        let run = tempfile::tempdir().unwrap();
        std::fs::copy(first.path().join("config.json"), run.path().join("config.json")).unwrap();
        let ck = |r: &std::path::Path| r.join("checkpoints").join("step-00000001");
        copy_dir(&ck(first.path()), &ck(run.path()));
        run
    };
    let (whole, split) = (from_step_1(), from_step_1());
    train_on_flex(&f.data, &c, 8, whole.path(), one_step(Start::Resume)).unwrap();
    let two = [device.clone(), device.clone()];
    let r = train_deformnet(&f.data, &c, 8, split.path(), one_step(Start::Resume), &two, &NoProgress).unwrap();
    assert_eq!(r.step, 2);
    let (start, _, _) = load_trained(first.path(), Some(1), &device).unwrap();
    let (a, _, _) = load_trained(whole.path(), Some(2), &device).unwrap();
    let (b, _, _) = load_trained(split.path(), Some(2), &device).unwrap();
    let (w0, wa, wb) = (weights(&start), weights(&a), weights(&b));
    let moved = wa.iter().zip(&w0).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
    let worst = wa.iter().zip(&wb).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
    assert!(worst < 1e-6 && moved > 1e-4, "split vs whole differ by {worst}; the step moved weights by {moved}");

    let e = train_deformnet(
        &f.data,
        &c,
        8,
        tempfile::tempdir().unwrap().path(),
        one_step(Start::Fresh),
        &[device.clone(), device.clone(), device.clone()],
        &NoProgress,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("cannot be split over 3 devices"), "{e}");
}

/// A run whose weights blow up (an absurd learning rate) gets non-finite offsets: those steps
/// are skipped with a warning, `max_bad_steps` of them in a row stop the run with a clear
/// error, and the checkpoints written before stay loadable.
#[test]
fn a_diverging_run_skips_then_stops_and_keeps_its_checkpoint() {
    let f = fixture();
    let device = Device::flex();
    let mut c = config();
    c.learning_rate = 1e30;
    c.final_learning_rate = 1e30;
    c.max_bad_steps = 2;
    c.checkpoint_every = 1;
    c.validate_every = 0;
    let run = tempfile::tempdir().unwrap();
    let e = train_on_flex(&f.data, &c, 8, run.path(), Session::to_end(Start::Fresh)).unwrap_err().to_string();
    assert!(e.contains("training diverged") && e.contains("2 steps in a row"), "{e}");
    let steps = CheckpointStore::new(run.path(), c.keep_last).unwrap().steps().unwrap();
    let last = *steps.last().expect("the steps before the divergence were saved");
    assert!(load_trained(run.path(), Some(last), &device).is_ok());
}

/// The loader builds each batch's items in parallel on rayon's pool and a prefetch thread: its
/// batches equal those of the same items loaded one at a time on this thread, for every epoch.
#[test]
fn parallel_loading_gives_the_batches_of_one_thread() {
    use crate::data::batch::{Batcher, LoaderConfig, ShapeViewBatcher, ShapeViewLoader};
    let f = fixture();
    let device = Device::flex();
    let config = LoaderConfig { batch_size: 2, shuffle: true, seed: 9, drop_last: true, prefetch: 2 };
    let loader = ShapeViewLoader::new(Arc::clone(&f.data.train), config).unwrap();
    let values = |t: Tensor<4>| t.try_into_vec_as::<f32>().unwrap();
    let points = |t: Tensor<3>| t.try_into_vec_as::<f32>().unwrap();
    for epoch in [0, 1] {
        let order = loader.order(epoch);
        let mut batches = 0;
        for (batch, chunk) in loader.epoch(epoch, &device).zip(order.chunks(2)) {
            let batch = batch.unwrap();
            let items = chunk.iter().map(|&i| f.data.train.get(i, epoch).unwrap()).collect();
            let naive = ShapeViewBatcher.batch(items, &device).unwrap();
            assert_eq!(
                (&batch.targets, &batch.templates, &batch.views),
                (&naive.targets, &naive.templates, &naive.views)
            );
            assert_eq!(values(batch.images), values(naive.images));
            assert_eq!(points(batch.target_points), points(naive.target_points));
            assert_eq!(points(batch.template_points), points(naive.template_points));
            batches += 1;
        }
        assert_eq!(batches, loader.num_batches());
    }
}
