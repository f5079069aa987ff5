//! Training DeformNet from Rust, without the CLI: generate a tiny synthetic dataset, prepare its
//! cache, build the training and validation sets, train a tiny network for a few steps and read
//! the validation figures. Everything lives in a temporary folder; nothing is downloaded.
//!
//! ```text
//! cargo run --example train_from_rust
//! ```
//!
//! `deformnet synth`, `deformnet prepare` and `deformnet train` do the same steps on the command
//! line; a real run uses `DeformNetConfig::small()` or `::paper()` and thousands of steps.

use std::sync::Arc;

use burn::tensor::Device;
use deformnet::data::batch::{DatasetConfig, ImageConfig, RandomSameCategory, ShapeViewDataset, TemplatePool};
use deformnet::data::cache::{ExistingFiles, PrepareConfig, ShapeCache, prepare_cache};
use deformnet::data::synth::{SynthConfig, write_synthetic};
use deformnet::data::{Category, IndexOptions, R2N2_TRAIN_FRACTION, ShapeIndex, ShapeRecord, Split, Subset};
use deformnet::model::DeformNetConfig;
use deformnet::model::inception::InceptionTrunkConfig;
use deformnet::progress::{NoProgress, Progress};
use deformnet::train::deformnet::{DeformTrainConfig, TemplateChoice, TrainData, train_deformnet};
use deformnet::train::{Session, Start};

const STEPS: u64 = 20;

/// Prints the training loop's status lines (loss, validation) and warnings.
struct PrintStatus;

impl Progress for PrintStatus {
    fn status(&self, message: &str) {
        println!("  {message}");
    }
    fn warn(&self, message: &str) {
        eprintln!("  warning: {message}");
    }
}

fn main() -> deformnet::Result<()> {
    deformnet::backend::pin_allocator_thresholds();
    let dir = tempfile::tempdir().map_err(|e| deformnet::Error::io("temporary folder", e))?;

    // Four chairs and four cars, two views each, in the ShapeNet / 3D-R2N2 layouts.
    let synth = SynthConfig {
        per_category: 4,
        views: 2,
        categories: vec![Category::Chair, Category::Car],
        ..Default::default()
    };
    let roots = write_synthetic(dir.path().join("synth"), &synth, &NoProgress)?.roots;
    let index = ShapeIndex::scan(&roots, &IndexOptions::default(), &NoProgress)?;

    // The cache training reads: surface samples, voxels and the FFD basis of every shape (fewer
    // points than the default 1024 / 16384, to be quick).
    let prepare = PrepareConfig { sparse_points: 128, dense_points: 256, ..PrepareConfig::default() };
    let cache = ShapeCache::create(dir.path().join("cache"), &prepare, ExistingFiles::Reuse)?;
    let prepared = prepare_cache(&index, &cache, ExistingFiles::Reuse, &NoProgress)?;
    println!("{} shapes indexed, {} prepared in {}", index.len(), prepared.prepared, cache.dir().display());

    // A network small enough to train in seconds, with the paper's training settings otherwise.
    let model = DeformNetConfig::new(InceptionTrunkConfig::small(), 8, vec![4, 8, 8], vec![2, 2, 2], 8, vec![8, 4]);
    let mut config = DeformTrainConfig::paper(model, TemplateChoice::RandomSameCategory, STEPS as usize);
    config.batch_size = 2;
    config.log_every = 5;
    config.validate_every = 10;
    config.checkpoint_every = 10;

    // Targets of the train split, each deformed from a random training shape of its category;
    // the test split's shapes are the held-out validation targets.
    let split = Split::r2n2(&index, R2N2_TRAIN_FRACTION)?;
    let train = split.select(&index, Subset::Train);
    let (pool, _) = TemplatePool::cached(&train, &cache);
    let image = ImageConfig { size: config.model.image_size() as u32, ..ImageConfig::default() };
    let dataset = |records: &[&ShapeRecord], seed: u64| -> deformnet::Result<Arc<ShapeViewDataset>> {
        let sampler = Box::new(RandomSameCategory { seed });
        let data_config = DatasetConfig { image, dense_targets: false, seed };
        let (set, _skipped) =
            ShapeViewDataset::new(records, cache.clone(), pool.clone(), sampler, data_config, Arc::new(NoProgress))?;
        Ok(Arc::new(set))
    };
    let data = TrainData {
        train: dataset(&train, config.seed)?,
        validation: Some(dataset(&split.select(&index, Subset::Test), config.seed + 1)?),
        correspondences: None,
    };

    // The run folder gets config.json, metrics.jsonl and checkpoints/; `Start::Resume` continues it.
    let run = dir.path().join("run");
    println!("training {STEPS} steps at batch {} into {}", config.batch_size, run.display());
    let report =
        train_deformnet(&data, &config, STEPS, &run, Session::to_end(Start::Fresh), &[Device::flex()], &PrintStatus)?;
    let v = report.last_validation.expect("a run validates at its last step");
    println!(
        "after {} steps ({:.1} s): validation Chamfer {:.5} against the templates' {:.5} (ratio {:.3}, {} items)",
        report.step, report.seconds, v.chamfer, v.template_chamfer, v.ratio, v.items
    );
    Ok(())
}
