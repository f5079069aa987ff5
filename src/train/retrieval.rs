//! Training the retrieval embedding: batches of P shapes x K augmented views, a metric loss,
//! Adam with a cosine schedule, periodic recall on held-out views, on the shared [`drive`] loop
//! (every step's randomness derives from `(seed, step)`, so resume is exact).
//!
//! A run folder holds what every run holds (`config.json`, `metrics.jsonl`, `checkpoints/`),
//! and beside it `embedding.json` and `embedding.bpk` (the newest network, what
//! [`Embedder::load`] reads) and `train_state.json` (the config and the recall curve, written
//! last). Runs written before `checkpoints/` existed resume from their top-level
//! `embedding.bpk` and `optimizer.bpk`.

use std::path::Path;

use burn::nn::loss::{CrossEntropyLoss, CrossEntropyLossConfig};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use rand::seq::index::sample;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::LoopState;
use super::driver::{RunPolicy, Schedule, StepFigures, StepOutcome, TrainTask, ValidationFigures, drive};
use crate::data::batch::preprocess_rgba;
use crate::data::{ShapeKey, derive_seed};
use crate::model::embedding::{EmbeddingNet, EmbeddingNetConfig};
use crate::progress::Progress;
use crate::retrieval::augment::{AugmentConfig, augment};
use crate::retrieval::{Embedder, MetricLoss, ViewSet, image_config, split_view_recall};
use crate::{Error, Result};

pub use super::session::{Session, Start};

/// The run's state and report, in the run folder.
pub const TRAIN_STATE_FILE: &str = "train_state.json";
/// The optimizer of runs written before `checkpoints/` existed.
pub const OPTIMIZER_FILE: &str = "optimizer.bpk";
/// Checkpoints kept (the newest ones; a damaged newest one falls back to the one before).
const KEEP_CHECKPOINTS: usize = 2;

/// Everything a run depends on (saved in the run's state).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RetrievalTrainConfig {
    /// The embedding network's architecture.
    pub net: EmbeddingNetConfig,
    /// The metric loss on the embeddings.
    pub loss: MetricLoss,
    /// P: shapes per batch.
    pub shapes_per_batch: usize,
    /// K: views per shape in a batch.
    pub views_per_shape: usize,
    /// Total steps of the run (a resumed run continues to this count).
    pub steps: usize,
    /// Adam's rate at step 0, decayed by a cosine to 0 at `steps`.
    pub learning_rate: f64,
    /// The run's seed (model initialization, each step's batch and augmentation).
    pub seed: u64,
    /// The image augmentation of the training views.
    pub augment: AugmentConfig,
    /// Recall on the held-out views every this many steps (and at the end); 0: only at the end.
    pub eval_every: usize,
    /// Checkpoint every this many steps (and at the end); 0: only at the end.
    pub checkpoint_every: usize,
    /// Weight of the auxiliary category cross-entropy beside the metric loss; needs the
    /// network's classifier ([`EmbeddingNetConfig::categories`]). 0: metric loss only (runs
    /// saved before it existed read 0).
    #[serde(default)]
    pub category_weight: f64,
    /// Consecutive steps with a non-finite loss that stop the run (runs saved before it existed
    /// read 5).
    #[serde(default = "default_max_bad_steps")]
    pub max_bad_steps: usize,
}

fn default_max_bad_steps() -> usize {
    5
}

impl RetrievalTrainConfig {
    /// Defaults for a run of `net` over `steps` steps: 16 shapes x 4 views, Adam at 1e-3.
    pub fn new(net: EmbeddingNetConfig, steps: usize) -> Self {
        RetrievalTrainConfig {
            net,
            loss: MetricLoss::default(),
            shapes_per_batch: 16,
            views_per_shape: 4,
            steps,
            learning_rate: 1e-3,
            seed: 0,
            augment: AugmentConfig::default(),
            eval_every: 200,
            checkpoint_every: 500,
            category_weight: 0.0,
            max_bad_steps: default_max_bad_steps(),
        }
    }

    fn validate(&self, train: &ViewSet) -> Result<()> {
        self.net.validate()?;
        self.augment.validate()?;
        if self.shapes_per_batch < 2 || self.views_per_shape < 2 || train.len() < self.shapes_per_batch {
            return Err(Error::InvalidArgument(format!(
                "a batch needs 2 or more shapes and views per shape, and the training set {} shapes or more; got {} x {} and {} shapes",
                self.shapes_per_batch,
                self.shapes_per_batch,
                self.views_per_shape,
                train.len()
            )));
        }
        if !(self.category_weight >= 0.0 && self.category_weight.is_finite()) {
            return Err(Error::InvalidArgument(format!(
                "the category weight must be 0 or more, got {}",
                self.category_weight
            )));
        }
        if self.category_weight > 0.0 {
            let classes = self.net.categories.unwrap_or(0);
            if let Some(k) = train.shapes().iter().find(|k| k.category.index() >= classes) {
                return Err(Error::InvalidArgument(format!(
                    "a category weight needs the network's category classifier with a class for every category ({} has index {}, the classifier {classes} classes)",
                    k.category.name(),
                    k.category.index()
                )));
            }
        }
        if self.max_bad_steps == 0 {
            return Err(Error::InvalidArgument("max_bad_steps must be at least 1".into()));
        }
        if !(self.learning_rate > 0.0 && self.learning_rate.is_finite()) {
            return Err(Error::InvalidArgument(format!("learning rate must be positive, got {}", self.learning_rate)));
        }
        Ok(())
    }

    fn rate_at(&self, step: u64) -> f64 {
        let t = step as f64 / self.steps.max(1) as f64;
        self.learning_rate * 0.5 * (1.0 + (std::f64::consts::PI * t).cos())
    }
}

/// One evaluation of the held-out views.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RecallPoint {
    /// Steps done at the evaluation.
    pub step: usize,
    /// Recall at 1 of the held-out views.
    pub recall_at_1: f32,
    /// Recall at 5 of the held-out views.
    pub recall_at_5: f32,
}

/// What a run has done so far (the content of `train_state.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainState {
    /// The run's config.
    pub config: RetrievalTrainConfig,
    /// Steps done.
    pub step: usize,
    /// Mean loss of the last steps before the checkpoint; `None` before the first step of a
    /// call (JSON has no NaN: it would be written as `null`).
    #[serde(default)]
    pub recent_loss: Option<f32>,
    /// Every evaluation of the held-out views so far, in step order.
    pub recalls: Vec<RecallPoint>,
}

/// Consecutive steps between two `train` records of `metrics.jsonl`.
const LOG_EVERY: usize = 25;
/// The recent losses averaged into [`TrainState::recent_loss`].
const RECENT_LOSSES: usize = 50;

/// The figures of one step (and the means of a `train` record).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct RetrievalFigures {
    /// The step's loss: the metric loss plus the weighted category cross-entropy.
    pub loss: f64,
}

impl StepFigures for RetrievalFigures {
    fn loss(&self) -> f64 {
        self.loss
    }

    fn accumulate(&mut self, other: &Self) {
        self.loss += other.loss;
    }

    fn divide(&mut self, n: f64) {
        self.loss /= n;
    }

    fn status(&self) -> String {
        format!("loss {:.4}", self.loss)
    }
}

/// Recall of the held-out views (see [`split_view_recall`]), one validation pass.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Recall {
    /// Recall at 1 of the held-out views.
    pub recall_at_1: f32,
    /// Recall at 5 of the held-out views.
    pub recall_at_5: f32,
}

impl ValidationFigures for Recall {
    fn figure(&self) -> f64 {
        1.0 - self.recall_at_1 as f64
    }

    fn status(&self) -> String {
        format!("recall@1 {:.3}", self.recall_at_1)
    }
}

/// The embedding's part of a run: its batches, loss, recall and the files beside the checkpoints.
struct RetrievalTask<'a> {
    train: &'a ViewSet,
    heldout: Option<&'a ViewSet>,
    state: TrainState,
    recent: Vec<f32>,
    device: Device,
    cross_entropy: CrossEntropyLoss,
}

impl RetrievalTask<'_> {
    /// The inputs and labels of the 0-based `step`: P shapes x K views, each augmented with a
    /// seed of its own.
    fn batch(&self, step: u64) -> (Tensor<4>, Vec<usize>, Vec<i64>) {
        let config = &self.state.config;
        let train = self.train;
        let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(&[config.seed, step, 0x7e7a]));
        let shapes = sample(&mut rng, train.len(), config.shapes_per_batch).into_vec();
        let mut jobs = Vec::with_capacity(config.shapes_per_batch * config.views_per_shape);
        for (label, &s) in shapes.iter().enumerate() {
            let n = train.views(s).len();
            let k = config.views_per_shape;
            // Distinct views while the shape has enough, else repeats (augmented apart).
            let views = if n >= k {
                sample(&mut rng, n, k).into_vec()
            } else {
                (0..k).map(|_| rng.random_range(0..n)).collect()
            };
            for v in views {
                jobs.push((label, s, v, rng.random::<u64>()));
            }
        }
        let image = image_config(&config.net);
        let flat: Vec<f32> = jobs
            .par_iter()
            .flat_map_iter(|&(_, s, v, seed)| {
                let im = augment(&train.views(s)[v], &config.augment, &mut ChaCha8Rng::seed_from_u64(seed));
                preprocess_rgba(&im, &image)
            })
            .collect();
        let size = config.net.input_size();
        let x = Tensor::<4>::from_data(TensorData::new(flat, [jobs.len(), 3, size, size]), &self.device);
        let labels = jobs.iter().map(|&(label, ..)| label).collect();
        let categories = jobs.iter().map(|&(_, s, ..)| train.shapes()[s].category.index() as i64).collect();
        (x, labels, categories)
    }
}

impl TrainTask for RetrievalTask<'_> {
    type Model = EmbeddingNet;
    type Config = RetrievalTrainConfig;
    type Figures = RetrievalFigures;
    type Validation = Recall;
    const RESUME_MAY_CHANGE: &'static [&'static str] = &["steps"];

    fn config(&self) -> &RetrievalTrainConfig {
        &self.state.config
    }

    fn policy(&self) -> RunPolicy {
        let c = &self.state.config;
        RunPolicy {
            seed: c.seed,
            log_every: LOG_EVERY,
            validate_every: c.eval_every,
            checkpoint_every: c.checkpoint_every,
            keep_last: KEEP_CHECKPOINTS,
            max_bad_steps: c.max_bad_steps,
        }
    }

    fn device(&self) -> &Device {
        &self.device
    }

    fn init_model(&self, device: &Device) -> Result<EmbeddingNet> {
        Ok(self.state.config.net.init(device))
    }

    fn optimizer(&self) -> ModuleOptimizer {
        AdamConfig::new().init()
    }

    fn schedule(&self) -> Result<Schedule> {
        let config = self.state.config.clone();
        Ok(Schedule::OfStep(Box::new(move |step| config.rate_at(step))))
    }

    fn step(&mut self, net: &EmbeddingNet, step: u64, _: &dyn Progress) -> Result<StepOutcome<RetrievalFigures>> {
        let (x, labels, categories) = self.batch(step);
        let config = &self.state.config;
        let embeddings = net.forward(x);
        let mut loss = config.loss.forward(embeddings.clone(), &labels)?;
        if config.category_weight > 0.0
            && let Some(logits) = net.category_logits(embeddings)
        {
            let n = categories.len();
            let targets = Tensor::<1, Int>::from_data(TensorData::new(categories, [n]), &self.device);
            loss = loss + self.cross_entropy.forward(logits, targets).mul_scalar(config.category_weight);
        }
        let value = loss.clone().into_scalar::<f32>();
        let grads = GradientsParams::from_grads(loss.backward(), net);
        self.state.step = step as usize + 1;
        if value.is_finite() {
            self.recent.push(value);
            if self.recent.len() > RECENT_LOSSES {
                self.recent.remove(0);
            }
            self.state.recent_loss = Some(self.recent.iter().sum::<f32>() / self.recent.len() as f32);
        }
        Ok(StepOutcome { grads: vec![(grads, self.device.clone())], figures: RetrievalFigures { loss: value as f64 } })
    }

    fn validate(&mut self, net: &EmbeddingNet, step: u64) -> Result<Option<Recall>> {
        let Some(heldout) = self.heldout else { return Ok(None) };
        let plain = self.device.clone().inner();
        let embedder = Embedder::new(&net.valid(), self.state.config.net.clone(), &plain);
        let [recall_at_1, recall_at_5] = heldout_recall(&embedder, heldout, &self.state.config.net)?;
        self.state.recalls.push(RecallPoint { step: step as usize, recall_at_1, recall_at_5 });
        Ok(Some(Recall { recall_at_1, recall_at_5 }))
    }

    fn holds_legacy_run(&self, run: &Path) -> bool {
        run.join(TRAIN_STATE_FILE).exists()
    }

    fn restore_legacy(
        &self,
        run: &Path,
        net: EmbeddingNet,
        optimizer: ModuleOptimizer,
    ) -> Result<Option<(EmbeddingNet, ModuleOptimizer, u64)>> {
        let weights = run.join(crate::retrieval::EMBEDDING_WEIGHTS_FILE);
        let optim_path = run.join(OPTIMIZER_FILE);
        if !weights.is_file() || !optim_path.is_file() {
            return Ok(None);
        }
        let net = net.try_load_file(&weights).map_err(|e| Error::format(&weights, format!("cannot load: {e}")))?;
        let optimizer =
            optimizer.load(&optim_path).map_err(|e| Error::format(&optim_path, format!("cannot load: {e}")))?;
        Ok(Some((net, optimizer, self.state.step as u64)))
    }

    /// The checkpoint decides where the run stands; the report may be older (a stop between the
    /// writes) or name a checkpoint that was unusable: then the run's network and report are
    /// rewritten to match the checkpoint (only the files that lag: re-saving the checkpoint
    /// itself would first remove the one usable folder).
    fn resumed(&mut self, run: &Path, net: &EmbeddingNet, step: u64, progress: &dyn Progress) -> Result<()> {
        let reported = self.state.step;
        self.state.step = step as usize;
        self.state.recalls.retain(|p| p.step as u64 <= step);
        if reported as u64 != step {
            progress.warn(&format!(
                "{} says step {reported}, the newest usable checkpoint is step {step}: continuing from it",
                run.join(TRAIN_STATE_FILE).display()
            ));
            write_outputs(net, &self.state, run)?;
        }
        Ok(())
    }

    fn checkpointed(&mut self, run: &Path, net: &EmbeddingNet, state: &LoopState) -> Result<()> {
        self.state.step = state.step as usize;
        write_outputs(net, &self.state, run)
    }
}

/// Trains (or continues training) in `run` and returns the state at the end of this call, on
/// the rules of [`drive`]. `heldout` views give the periodic recall (see
/// [`split_view_recall`]); `None` skips it. A resumed run takes its config from the run
/// (`train_state.json`) with `config`'s step count.
///
/// # Errors
/// Those of [`drive`], an invalid config, and a resume with another network config.
pub fn train_retrieval(
    train: &ViewSet,
    heldout: Option<&ViewSet>,
    config: &RetrievalTrainConfig,
    run: &Path,
    session: Session,
    device: &Device,
    progress: &dyn Progress,
) -> Result<TrainState> {
    let state = match session.start {
        Start::Fresh => TrainState { config: config.clone(), step: 0, recent_loss: None, recalls: Vec::new() },
        Start::Resume => {
            let state_path = run.join(TRAIN_STATE_FILE);
            // A run killed between its first checkpoint and its first report has no report yet:
            // it resumes from the checkpoint, and the report is written from it.
            let mut state = if state_path.is_file() {
                read_state(&state_path)?
            } else {
                TrainState { config: read_run_config(run)?, step: 0, recent_loss: None, recalls: Vec::new() }
            };
            if state.config.net != config.net {
                let problem =
                    crate::CheckpointProblem::Foreign("the run was trained with another network config".into());
                return Err(Error::Checkpoint { path: state_path, problem });
            }
            state.config.steps = config.steps;
            state
        }
    };
    state.config.validate(train)?;
    let device = crate::backend::with_autodiff(device);
    let cross_entropy = CrossEntropyLossConfig::new().init(&device);
    let mut task = RetrievalTask { train, heldout, state, recent: Vec::new(), device, cross_entropy };
    let total = task.state.config.steps as u64;
    drive(&mut task, total, run, session, progress)?;
    Ok(task.state)
}

/// Recall@1 and @5 of [`split_view_recall`] on clean (not augmented) views.
pub fn heldout_recall(embedder: &Embedder, views: &ViewSet, config: &EmbeddingNetConfig) -> Result<[f32; 2]> {
    let embedded: Vec<(ShapeKey, Vec<f32>)> = (0..views.len())
        .map(|i| Ok((views.shapes()[i].clone(), embedder.embed_rgba(views.views(i))?)))
        .collect::<Result<_>>()?;
    let r = split_view_recall(config, &embedded, &[1, 5])?;
    Ok([r[0], r[1]])
}

/// The run's current network (what [`Embedder::load`] reads) and its report.
fn write_outputs(net: &EmbeddingNet, state: &TrainState, run: &Path) -> Result<()> {
    Embedder::save_net(net, &state.config.net, run)?;
    crate::io::write_json(run.join(TRAIN_STATE_FILE), state, "the training state")
}

/// The config of the retrieval run in `run`: its `config.json`, or for runs written before the
/// shared driver, the config inside `train_state.json`.
pub fn read_run_config(run: &Path) -> Result<RetrievalTrainConfig> {
    let recorded = run.join(super::run_dir::CONFIG_FILE);
    if recorded.is_file() {
        crate::io::read_json(&recorded, "a retrieval training config")
    } else {
        Ok(read_state(&run.join(TRAIN_STATE_FILE))?.config)
    }
}

/// Reads a run's `train_state.json` at `path`.
pub fn read_state(path: &Path) -> Result<TrainState> {
    crate::io::read_json(path, "a retrieval training state")
}

#[cfg(test)]
#[path = "retrieval_tests.rs"]
mod tests;
