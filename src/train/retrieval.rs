//! Training the retrieval embedding: batches of P shapes x K augmented views, a metric loss,
//! Adam with a cosine schedule, periodic recall on held-out views, atomic checkpoints and
//! exact resume (every step's randomness derives from `(seed, step)`).
//!
//! A run folder holds `checkpoints/` (a [`CheckpointStore`]: weights and optimizer of one step
//! in one folder renamed into place, what `--resume` reads), `embedding.json` and
//! `embedding.bpk` (the newest network, what [`Embedder::load`] reads) and `train_state.json`
//! (the config and the recall curve, written last). Runs written before `checkpoints/` existed
//! resume from their top-level `embedding.bpk` and `optimizer.bpk`.

use std::path::Path;

use burn::nn::loss::CrossEntropyLossConfig;
use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use rand::seq::index::sample;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::data::batch::preprocess_rgba;
use crate::data::{ShapeKey, derive_seed};
use crate::model::embedding::{EmbeddingNet, EmbeddingNetConfig};
use crate::progress::Progress;
use crate::retrieval::augment::{AugmentConfig, augment};
use crate::retrieval::{Embedder, MetricLoss, ViewSet, image_config, split_view_recall};
use crate::{Error, Result};

pub use super::session::{Session, Start};
use super::{CheckpointStore, LoopState, RngState};

pub const TRAIN_STATE_FILE: &str = "train_state.json";
/// The optimizer of runs written before `checkpoints/` existed.
pub const OPTIMIZER_FILE: &str = "optimizer.bpk";
/// Checkpoints kept (the newest ones; a damaged newest one falls back to the one before).
const KEEP_CHECKPOINTS: usize = 2;

/// Everything a run depends on (saved in the run's state).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RetrievalTrainConfig {
    pub net: EmbeddingNetConfig,
    pub loss: MetricLoss,
    /// P: shapes per batch.
    pub shapes_per_batch: usize,
    /// K: views per shape in a batch.
    pub views_per_shape: usize,
    /// Total steps of the run (a resumed run continues to this count).
    pub steps: usize,
    /// Adam's rate at step 0, decayed by a cosine to 0 at `steps`.
    pub learning_rate: f64,
    pub seed: u64,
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
}

impl RetrievalTrainConfig {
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
        if !(self.learning_rate > 0.0 && self.learning_rate.is_finite()) {
            return Err(Error::InvalidArgument(format!("learning rate must be positive, got {}", self.learning_rate)));
        }
        Ok(())
    }

    fn rate_at(&self, step: usize) -> f64 {
        let t = step as f64 / self.steps.max(1) as f64;
        self.learning_rate * 0.5 * (1.0 + (std::f64::consts::PI * t).cos())
    }
}

/// One evaluation of the held-out views.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RecallPoint {
    pub step: usize,
    pub recall_at_1: f32,
    pub recall_at_5: f32,
}

/// What a run has done so far (the content of `train_state.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainState {
    pub config: RetrievalTrainConfig,
    /// Steps done.
    pub step: usize,
    /// Mean loss of the last steps before the checkpoint.
    pub recent_loss: f32,
    pub recalls: Vec<RecallPoint>,
}

/// Trains (or continues training) in `run` and returns the state at the end of this call. `heldout` views
/// give the periodic recall (see [`split_view_recall`]); `None` skips it.
pub fn train_retrieval(
    train: &ViewSet,
    heldout: Option<&ViewSet>,
    config: &RetrievalTrainConfig,
    run: &Path,
    session: Session,
    device: &Device,
    progress: &dyn Progress,
) -> Result<TrainState> {
    let state_path = run.join(TRAIN_STATE_FILE);
    let ad = crate::backend::with_autodiff(device);
    let (mut state, mut net, mut optim) = match session.start {
        Start::Fresh => {
            if state_path.exists() || !CheckpointStore::new(run, KEEP_CHECKPOINTS)?.steps()?.is_empty() {
                return Err(Error::InvalidArgument(format!(
                    "{} already holds a training run; resume it or choose another folder",
                    run.display()
                )));
            }
            config.validate(train)?;
            std::fs::create_dir_all(run).map_err(|e| Error::io(run, e))?;
            let net = crate::backend::init_seeded(&ad, config.seed, || config.net.init(&ad));
            let state = TrainState { config: config.clone(), step: 0, recent_loss: f32::NAN, recalls: Vec::new() };
            (state, net, AdamConfig::new().init())
        }
        Start::Resume => {
            let mut state = read_state(&state_path)?;
            if state.config.net != config.net {
                return Err(Error::format(&state_path, "the run was trained with another network config"));
            }
            state.config.steps = config.steps;
            state.config.validate(train)?;
            let store = CheckpointStore::new(run, KEEP_CHECKPOINTS)?;
            let fresh = state.config.net.init(&ad);
            if let Some(r) = store.load_latest(fresh, AdamConfig::new().init(), None, progress)? {
                // The checkpoint decides where the run stands; the report may be older (a stop
                // between the writes) or name a checkpoint that was unusable: then the run's
                // network and report are rewritten to match the checkpoint.
                let reported = state.step;
                state.step = r.state.step as usize;
                state.recalls.retain(|p| p.step <= state.step);
                if reported != state.step {
                    progress.warn(&format!(
                        "{} says step {reported}, the newest usable checkpoint is step {}: continuing from it",
                        state_path.display(),
                        state.step
                    ));
                    // Only the files that lag: re-saving the checkpoint itself would first
                    // remove the one usable folder.
                    write_outputs(&r.model, &state, run)?;
                }
                (state, r.model, r.optimizer)
            } else {
                let weights = run.join(crate::retrieval::EMBEDDING_WEIGHTS_FILE);
                let net = state
                    .config
                    .net
                    .init(&ad)
                    .try_load_file(&weights)
                    .map_err(|e| Error::format(&weights, format!("cannot load: {e}")))?;
                let optim_path = run.join(OPTIMIZER_FILE);
                let optim = AdamConfig::new()
                    .init()
                    .load(&optim_path)
                    .map_err(|e| Error::format(&optim_path, format!("cannot load: {e}")))?;
                (state, net, optim)
            }
        }
    };
    let config = state.config.clone();
    let plain = ad.clone().inner();
    let image = image_config(&config.net);
    let size = config.net.input_size();
    let batch = config.shapes_per_batch * config.views_per_shape;
    let mut recent: Vec<f32> = Vec::new();
    let cross_entropy = CrossEntropyLossConfig::new().init(&ad);

    let started = std::time::Instant::now();
    let first_step = state.step;
    let end = session.max_steps.map_or(config.steps, |m| config.steps.min(first_step + m));
    progress.start("train", (end.saturating_sub(state.step)) as u64);
    while state.step < end {
        let step = state.step;
        let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(&[config.seed, step as u64, 0x7e7a]));
        let shapes = sample(&mut rng, train.len(), config.shapes_per_batch).into_vec();
        let mut jobs = Vec::with_capacity(batch);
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
        let inputs: Vec<(usize, Vec<f32>)> = jobs
            .par_iter()
            .map(|&(label, s, v, seed)| {
                let im = augment(&train.views(s)[v], &config.augment, &mut ChaCha8Rng::seed_from_u64(seed));
                (label, preprocess_rgba(&im, &image))
            })
            .collect();
        let labels: Vec<usize> = inputs.iter().map(|(l, _)| *l).collect();
        let flat: Vec<f32> = inputs.into_iter().flat_map(|(_, x)| x).collect();
        let x = Tensor::<4>::from_data(TensorData::new(flat, [batch, 3, size, size]), &ad);
        let embeddings = net.forward(x);
        let mut loss = config.loss.forward(embeddings.clone(), &labels)?;
        if config.category_weight > 0.0
            && let Some(logits) = net.category_logits(embeddings)
        {
            let categories: Vec<i64> =
                jobs.iter().map(|&(_, s, _, _)| train.shapes()[s].category.index() as i64).collect();
            let targets = Tensor::<1, Int>::from_data(TensorData::new(categories, [batch]), &ad);
            let ce = cross_entropy.forward(logits, targets);
            loss = loss + ce.mul_scalar(config.category_weight);
        }
        let value = loss.clone().into_scalar::<f32>();
        if !value.is_finite() {
            return Err(Error::InvalidArgument(format!("training diverged at step {step}: loss {value}")));
        }
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        net = optim.step(config.rate_at(step), net, grads);
        state.step += 1;
        recent.push(value);
        if recent.len() > 50 {
            recent.remove(0);
        }
        state.recent_loss = recent.iter().sum::<f32>() / recent.len() as f32;
        progress.advance(1);

        let out_of_time = session.max_seconds.is_some_and(|t| started.elapsed().as_secs_f64() >= t);
        let done = state.step == end || out_of_time;
        if let Some(h) = heldout.filter(|_| done || (config.eval_every > 0 && state.step % config.eval_every == 0)) {
            let embedder = Embedder::new(&net.valid(), config.net.clone(), &plain);
            let r = heldout_recall(&embedder, h, &config.net)?;
            state.recalls.push(RecallPoint { step: state.step, recall_at_1: r[0], recall_at_5: r[1] });
        }
        let last = state.recalls.last().map(|r| format!(" recall@1 {:.3}", r.recall_at_1)).unwrap_or_default();
        progress.status(&format!("loss {:.4}{last}", state.recent_loss));
        if done || (config.checkpoint_every > 0 && state.step % config.checkpoint_every == 0) {
            checkpoint(&net, &optim, &state, run)?;
        }
        if out_of_time {
            break;
        }
    }
    progress.finish();
    Ok(state)
}

/// Recall@1 and @5 of [`split_view_recall`] on clean (not augmented) views.
pub fn heldout_recall(embedder: &Embedder, views: &ViewSet, config: &EmbeddingNetConfig) -> Result<[f32; 2]> {
    let embedded: Vec<(ShapeKey, Vec<f32>)> = (0..views.len())
        .map(|i| Ok((views.shapes()[i].clone(), embedder.embed_rgba(views.views(i))?)))
        .collect::<Result<_>>()?;
    let r = split_view_recall(config, &embedded, &[1, 5])?;
    Ok([r[0], r[1]])
}

/// The resumable checkpoint first (weights and optimizer of one step, renamed into place as
/// one folder), then the run's current network for [`Embedder::load`], then the report.
fn checkpoint(net: &EmbeddingNet, optim: &burn::optim::ModuleOptimizer, state: &TrainState, run: &Path) -> Result<()> {
    // The loop draws its randomness from (seed, step): the generator recorded is not used.
    let loop_state = LoopState {
        step: state.step as u64,
        rng: RngState::capture(&ChaCha8Rng::seed_from_u64(state.config.seed)),
        data_position: 0,
        best: None,
    };
    CheckpointStore::new(run, KEEP_CHECKPOINTS)?.save(net, optim, None, &loop_state)?;
    write_outputs(net, state, run)
}

/// The run's current network (what [`Embedder::load`] reads) and its report.
fn write_outputs(net: &EmbeddingNet, state: &TrainState, run: &Path) -> Result<()> {
    Embedder::save_net(net, &state.config.net, run)?;
    let text = serde_json::to_string_pretty(state)
        .map_err(|e| Error::InvalidArgument(format!("cannot serialize the training state: {e}")))?;
    crate::io::write_atomic_bytes(run.join(TRAIN_STATE_FILE), text.as_bytes())
}

pub fn read_state(path: &Path) -> Result<TrainState> {
    crate::io::read_json(path, "a retrieval training state")
}

#[cfg(test)]
#[path = "retrieval_tests.rs"]
mod tests;
