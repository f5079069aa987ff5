//! `deformnet train`: DeformNet on a dataset and its cache, with retrieved templates.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use deformnet::data::cache::ShapeCache;
use deformnet::data::{Subset, spread, summarize_skipped};
use deformnet::model::{DeformNetConfig, NetworkChoice};
use deformnet::train::deformnet::{
    DeformTrainConfig, PointLoss, TemplateChoice, TrainData, read_run_config, train_deformnet,
};
use deformnet::train::deformnet_data::build_train_data;
use deformnet::train::{Session, Start};
use deformnet::{Error, Result};

use super::GlobalArgs;
use super::args::{DatasetArgs, scan};
use super::progress::Bar;

#[derive(Debug, clap::Args)]
pub struct TrainArgs {
    #[command(flatten)]
    pub dataset: DatasetArgs,
    /// Cache folder made by `deformnet prepare`.
    #[arg(long)]
    pub cache: PathBuf,
    #[arg(long)]
    pub split_file: Option<PathBuf>,
    /// Network: `small`, `paper` or a JSON file of a DeformNetConfig.
    #[arg(long, default_value = "small")]
    pub config: NetworkChoice,
    /// Total steps of the run (a resumed run continues to this count).
    #[arg(long, default_value_t = 10_000)]
    pub steps: u64,
    /// New run folder.
    #[arg(long, required_unless_present = "resume", conflicts_with = "resume")]
    pub out: Option<PathBuf>,
    /// Continue the run in this folder (its config.json is used) up to --steps.
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// A `train-retrieval` run with the index of the train split: templates are drawn from the
    /// 5 nearest shapes of each image.
    #[arg(long, required_unless_present_any = ["no_retrieval", "resume"])]
    pub retrieval: Option<PathBuf>,
    /// Random same-category templates instead of retrieved ones (the paper's "No Rtrv").
    #[arg(long, conflicts_with = "retrieval")]
    pub no_retrieval: bool,
    /// With --retrieval: this fraction of the training draws is a random shape of the category
    /// instead (validation always uses retrieved templates).
    #[arg(long, default_value_t = 0.0)]
    pub random_templates: f64,
    /// Data-parallel training over these wgpu adapters (indices as `deformnet info` lists them;
    /// with --backend wgpu), the batch split evenly; the first holds the model between steps.
    /// On a CPU backend every index is the same device (correct, not faster).
    #[arg(long, value_delimiter = ',')]
    pub devices: Vec<usize>,
    /// Group normalization with this many groups instead of batch normalization in the image
    /// trunk (new runs; for small per-device batches with --devices).
    #[arg(long, conflicts_with = "resume")]
    pub group_norm: Option<usize>,
    /// The point-set loss: Chamfer, or the paper's EMD on exact template-target matchings
    /// (solved once per pair, kept in CACHE/correspondences/).
    #[arg(long, value_enum, default_value_t = PointLossArg::Chamfer, conflicts_with = "resume")]
    pub loss: PointLossArg,
    /// Without the U-Net's skip connections (the ablation).
    #[arg(long)]
    pub no_skips: bool,
    /// Without the offset regularizers (the ablation).
    #[arg(long)]
    pub no_regularization: bool,
    #[arg(long, default_value_t = 16)]
    pub batch: usize,
    /// Adam's rate before the decay step.
    #[arg(long, default_value_t = 5e-4)]
    pub lr: f64,
    /// The rate after the decay step.
    #[arg(long, default_value_t = 5e-5)]
    pub final_lr: f64,
    /// Step of the decay (default: the paper's 20k, or 3/4 of a shorter run).
    #[arg(long)]
    pub decay_step: Option<usize>,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(long, default_value_t = 500)]
    pub validate_every: usize,
    #[arg(long, default_value_t = 500)]
    pub checkpoint_every: usize,
    /// Held-out (test split) shapes of the periodic validation, spread over the categories.
    #[arg(long, default_value_t = 200)]
    pub val_shapes: usize,
    /// Stop (with a checkpoint, resumable) after this many minutes.
    #[arg(long)]
    pub max_minutes: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PointLossArg {
    Chamfer,
    Emd,
}

fn fresh_config(a: &TrainArgs) -> Result<DeformTrainConfig> {
    let mut model: DeformNetConfig = a.config.resolve()?;
    if a.no_skips {
        model.skips = false;
    }
    if a.group_norm.is_some() {
        model.image.group_norm = a.group_norm;
    }
    let templates = match &a.retrieval {
        Some(r) if !a.no_retrieval => {
            TemplateChoice::Retrieval { index: r.clone(), random_fraction: a.random_templates }
        }
        _ => TemplateChoice::RandomSameCategory,
    };
    let mut c = DeformTrainConfig::paper(model, templates, a.steps as usize);
    if a.no_regularization {
        c.regularizer = c.regularizer.with_l1_weight(0.0).with_smoothness_weight(0.0);
    }
    c.loss = match a.loss {
        PointLossArg::Chamfer => PointLoss::Chamfer,
        PointLossArg::Emd => PointLoss::EmdCorrespondence,
    };
    c.batch_size = a.batch;
    c.learning_rate = a.lr;
    c.final_learning_rate = a.final_lr;
    if let Some(d) = a.decay_step {
        c.decay_step = d;
    }
    c.seed = a.seed;
    c.validate_every = a.validate_every;
    c.checkpoint_every = a.checkpoint_every;
    c.validate()?;
    Ok(c)
}

/// The datasets of the run: the dataset scanned and split here, the rest in the library.
fn datasets(
    a: &TrainArgs,
    config: &DeformTrainConfig,
    device: &burn::tensor::Device,
    bar: &Arc<Bar>,
) -> Result<TrainData> {
    let (index, split) = scan(&a.dataset, a.split_file.as_deref(), bar.as_ref())?;
    let cache = ShapeCache::open(&a.cache)?;
    let train = split.select(&index, Subset::Train);
    let test = spread(split.select(&index, Subset::Test), a.val_shapes);
    let built = build_train_data(&train, &test, &cache, config, device, bar.clone())?;
    report_skipped("template", &built.skipped_templates);
    report_skipped("target", &built.skipped_targets);
    Ok(built.data)
}

fn report_skipped(what: &str, skipped: &[deformnet::data::Skipped]) {
    for line in summarize_skipped(skipped, 10) {
        eprintln!("skipped {what} {line}");
    }
}

pub fn run(global: &GlobalArgs, a: TrainArgs) -> Result<()> {
    let (run, start) = match (&a.resume, &a.out) {
        (Some(r), _) => (r.clone(), Start::Resume),
        (None, Some(o)) => (o.clone(), Start::Fresh),
        (None, None) => return Err(Error::InvalidArgument("give a run folder to write or to resume".into())),
    };
    let config = match start {
        Start::Fresh => fresh_config(&a)?,
        Start::Resume => read_run_config(&run)?,
    };
    let device = global.device()?;
    if !a.devices.is_empty() && global.device.is_some() {
        return Err(Error::InvalidArgument(
            "give --device N (one adapter) or --devices A,B (several), not both".into(),
        ));
    }
    let devices = match a.devices.as_slice() {
        [] => vec![device.clone()],
        indices => indices
            .iter()
            .map(|&i| deformnet::backend::device(global.backend.into(), Some(i)))
            .collect::<Result<Vec<_>>>()?,
    };
    if devices.len() > 1 && config.model.image.group_norm.is_none() {
        eprintln!(
            "note: the image trunk uses batch normalization, so each device normalizes its piece of the batch \
             on its own statistics and the shared running statistics take one update per device and step \
             (start the run with --group-norm G for results independent of the split)"
        );
    }
    let bar = Arc::new(Bar::new());
    let data = datasets(&a, &config, &devices[0], &bar)?;
    println!(
        "training on {} shapes, validating on {} (templates: {:?}); run {}",
        data.train.len(),
        data.validation.as_ref().map_or(0, |v| v.len()),
        config.templates,
        run.display()
    );
    let session = Session { start, max_steps: None, max_seconds: a.max_minutes.map(|m| m * 60.0) };
    let t = Instant::now();
    let report = train_deformnet(&data, &config, a.steps, &run, session, &devices, bar.as_ref())?;
    println!("step {} after {:.1} s ({} skipped steps)", report.step, t.elapsed().as_secs_f64(), report.skipped_steps);
    if let Some(v) = &report.last_validation {
        println!(
            "validation: chamfer {:.5} vs undeformed template {:.5} ({:.3}x) on {} shapes",
            v.chamfer, v.template_chamfer, v.ratio, v.items
        );
        for c in &v.per_category {
            println!(
                "  {:<8} {:.5} vs {:.5} ({:.3}x, {} shapes)",
                c.category, c.chamfer, c.template_chamfer, c.ratio, c.items
            );
        }
    }
    if let Some(b) = report.best {
        println!("best validation chamfer {:.5} at step {}", b.value, b.step);
    }
    Ok(())
}
