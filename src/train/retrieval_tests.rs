use super::*;
use crate::data::{Category, synth};
use crate::model::inception::{BranchWidths, InceptionTrunkConfig};
use crate::progress::NoProgress;
use crate::render::{Camera, render_mesh};
use crate::testing::copy_dir;

/// `per_category` procedural shapes of each category, `views` renders each at `side` px.
fn tiny_views(per_category: usize, views: usize, side: u32) -> ViewSet {
    let mut shapes = Vec::new();
    let mut images = Vec::new();
    for c in Category::ALL {
        for k in 0..per_category {
            let shape = synth::generate(c, 100 + k as u64).unwrap();
            let ims = synth::sample_views(k as u64 * 31 + c.index() as u64, views)
                .iter()
                .map(|v| render_mesh(&shape.mesh, &Camera::from_view(v, side, side).unwrap(), shape.color))
                .collect();
            shapes.push(ShapeKey::new(c, format!("{}{k}", c.name())));
            images.push(ims);
        }
    }
    ViewSet::new(shapes, images).unwrap()
}

fn tiny_config(steps: usize) -> RetrievalTrainConfig {
    let trunk = InceptionTrunkConfig::new(32, 3, [8, 16], vec![vec![BranchWidths::new(8, [8, 8], [4, 4], 4)]]);
    let mut config = RetrievalTrainConfig::new(EmbeddingNetConfig::new(trunk).with_dim(32), steps);
    config.shapes_per_batch = 8;
    config.views_per_shape = 3;
    config.learning_rate = 3e-3;
    config.augment = AugmentConfig { crop_min: 0.92, jitter: 0.1, ..AugmentConfig::none() };
    config.eval_every = 0;
    config.checkpoint_every = 0;
    config
}

#[test]
fn a_few_hundred_steps_raise_recall_well_above_chance() {
    // 20 shapes; train on views 0-3, recall on the unseen views 4 (key) and 5 (query).
    let all = tiny_views(4, 6, 40);
    let (train, heldout) = (all.select_views(0..4), all.select_views(4..6));
    let config = tiny_config(300);
    let device = Device::flex();
    // The network training starts from: same seed, same generator.
    let net = crate::backend::init_seeded(&device, config.seed, || config.net.init(&device));
    let untrained = Embedder::new(&net, config.net.clone(), &device);
    let before = heldout_recall(&untrained, &heldout, &config.net).unwrap();
    let run = tempfile::tempdir().unwrap();
    let state = train_retrieval(
        &train,
        Some(&heldout),
        &config,
        run.path(),
        Session::to_end(Start::Fresh),
        &device,
        &NoProgress,
    )
    .unwrap();
    let after = state.recalls.last().unwrap();
    // Chance recall@1 is 1/20 = 0.05. Measured (seed 0): untrained 0.05, after 300 steps 0.75,
    // recall@5 1.0. (Unseeded random nets scored 0.35 to 0.55: they already see each shape's colour.)
    assert!(after.recall_at_1 >= 0.6, "recall@1 {:.2} (untrained {:.2})", after.recall_at_1, before[0]);
    assert!(after.recall_at_1 > before[0] + 0.25, "recall@1 {:.2} vs untrained {:.2}", after.recall_at_1, before[0]);

    // The checkpoint reloads to the same embeddings.
    let loaded = Embedder::load(run.path(), &device).unwrap();
    let again = heldout_recall(&loaded, &heldout, &config.net).unwrap();
    assert_eq!(again[0], after.recall_at_1);
}

#[test]
fn resume_continues_exactly() {
    // All runs share one start (the step-2 checkpoint, so the initialization is the same): A
    // then runs steps 2-3 in memory; B stops after step 2, reloads, runs 3; C resumes from the
    // layout of runs written before checkpoints/ (top-level weights and optimizer); D holds a
    // step-4 checkpoint beside the step-2 report, as a stop between the two writes leaves it.
    let train = tiny_views(1, 3, 32);
    let device = Device::flex();
    let mut cfg = tiny_config(4);
    cfg.shapes_per_batch = 4;
    let a = tempfile::tempdir().unwrap();
    let run = |dir: &Path, start, max_steps| {
        let session = Session { start, max_steps, max_seconds: None };
        train_retrieval(&train, None, &cfg, dir, session, &device, &NoProgress)
    };
    assert_eq!(run(a.path(), Start::Fresh, Some(2)).unwrap().step, 2);
    assert!(run(a.path(), Start::Fresh, None).is_err(), "a fresh start must not overwrite a run");
    let top = [TRAIN_STATE_FILE, crate::retrieval::EMBEDDING_WEIGHTS_FILE, crate::retrieval::EMBEDDING_CONFIG_FILE];
    let (b, c, d) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    for dir in [&b, &c, &d] {
        for f in top {
            std::fs::copy(a.path().join(f), dir.path().join(f)).unwrap();
        }
    }
    copy_dir(&a.path().join("checkpoints"), &b.path().join("checkpoints"));
    copy_dir(&a.path().join("checkpoints"), &d.path().join("checkpoints"));
    let step2 = a.path().join("checkpoints").join("step-00000002");
    std::fs::copy(step2.join("optimizer.bpk"), c.path().join(OPTIMIZER_FILE)).unwrap();

    let sa = run(a.path(), Start::Resume, None).unwrap();
    assert_eq!(run(b.path(), Start::Resume, Some(1)).unwrap().step, 3);
    let sb = run(b.path(), Start::Resume, None).unwrap();
    let sc = run(c.path(), Start::Resume, None).unwrap();
    assert_eq!((sa.step, sb.step, sc.step), (4, 4, 4));
    copy_dir(&a.path().join("checkpoints").join("step-00000004"), &d.path().join("checkpoints").join("step-00000004"));
    let sd = run(d.path(), Start::Resume, None).unwrap();
    assert_eq!(sd.step, 4, "the checkpoint, not the older report, says where the run stands");
    let embed = |dir: &Path| Embedder::load(dir, &device).unwrap().embed_rgba(train.views(0)).unwrap();
    assert_eq!(embed(a.path()), embed(b.path()));
    assert_eq!(embed(a.path()), embed(c.path()));
    assert_eq!(embed(a.path()), embed(d.path()), "the run's network was rewritten from the step-4 checkpoint");
    assert_eq!(read_state(&d.path().join(TRAIN_STATE_FILE)).unwrap().step, 4);
}

#[test]
fn the_category_weight_trains_the_classifier_and_needs_one() {
    let all = tiny_views(2, 6, 40);
    let (train, heldout) = (all.select_views(0..4), all.select_views(4..6));
    let mut config = tiny_config(80);
    config.category_weight = 1.0;
    let device = Device::flex();
    let run = tempfile::tempdir().unwrap();
    // Without a classifier in the network config the weight is refused, naming what is missing.
    let e = train_retrieval(&train, None, &config, run.path(), Session::to_end(Start::Fresh), &device, &NoProgress)
        .unwrap_err()
        .to_string();
    assert!(e.contains("category classifier"), "{e}");

    config.net.categories = Some(Category::ALL.len());
    let accuracy = |net: &EmbeddingNet| {
        let image = image_config(&config.net);
        let (mut right, mut total) = (0, 0);
        for s in 0..heldout.len() {
            let side = config.net.input_size();
            let flat: Vec<f32> = heldout.views(s).iter().flat_map(|v| preprocess_rgba(v, &image)).collect();
            let n = heldout.views(s).len();
            let x = Tensor::<4>::from_data(TensorData::new(flat, [n, 3, side, side]), &device);
            let logits = net.category_logits(net.forward(x)).unwrap();
            let predicted = logits.argmax(1).into_data().convert::<i64>().try_into_vec::<i64>().unwrap();
            right += predicted.iter().filter(|&&p| p as usize == heldout.shapes()[s].category.index()).count();
            total += n;
        }
        right as f32 / total as f32
    };
    let untrained = crate::backend::init_seeded(&device, config.seed, || config.net.init(&device));
    let before = accuracy(&untrained);
    train_retrieval(&train, None, &config, run.path(), Session::to_end(Start::Fresh), &device, &NoProgress).unwrap();
    let weights = run.path().join(crate::retrieval::EMBEDDING_WEIGHTS_FILE);
    let trained = config.net.init(&device).try_load_file(&weights).unwrap();
    let after = accuracy(&trained);
    // Chance is 0.2 (5 categories). Measured (seed 0): untrained 0.20, after 80 steps 1.00.
    assert!(after >= 0.7 && after > before + 0.3, "accuracy {after:.2} (untrained {before:.2})");
}
