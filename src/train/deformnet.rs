//! Training DeformNet end to end through the FFD layer (paper, sections 3 and 4): the network
//! predicts control-point offsets for an (image, template) pair, the template's points are
//! deformed, and the loss is the Chamfer distance to the target's points plus the offset
//! regularizers. burn's Adam and step schedule; a hand-written loop because exact resume needs
//! checkpoints between epochs (see [`CheckpointStore`]).
//!
//! A run folder holds `config.json` (the [`DeformTrainConfig`], checked on resume),
//! `metrics.jsonl` (training and validation records) and `checkpoints/`.

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use burn::lr_scheduler::module_lr_scheduler::ModuleLrScheduler;
use burn::lr_scheduler::step::StepLrSchedulerConfig;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer, MultiGradientsParams};
use burn::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::correspondences::CorrespondenceStore;
use super::validate::{Validation, validate};
use super::{BestMetric, CheckpointStore, LoopState, MetricsLog, RngState, Session, Start, record_config};
use crate::data::batch::{LoaderConfig, ShapeViewBatch, ShapeViewDataset, ShapeViewLoader};
use crate::model::{DeformNet, DeformNetConfig};
use crate::ops::BatchReduction;
use crate::ops::chamfer::{ChamferOptions, chamfer_distance};
use crate::ops::emd::emd_loss;
use crate::ops::ffd::ffd_displace_grid;
use crate::ops::host::read_scalar;
use crate::ops::regularize::{DeformRegularization, DeformRegularizerConfig};
use crate::progress::Progress;
use crate::{Error, Result};

/// The paper's regularizer weight, `lambda = 0.05`, is against a Chamfer distance summed over
/// the points (1024 per cloud) and, read the same way, regularizers summed over the offsets.
/// This crate's Chamfer loss is a mean over the points and its regularizers are means (over
/// the 192 offset values, over the 144 lattice edges), so the same balance is
/// `0.05 * 192 / 1024` on the L1 term and `0.05 * 144 / 1024` on the smoothness term.
pub fn paper_regularizer(points: usize, lattice_size: usize) -> DeformRegularizerConfig {
    let n = lattice_size;
    let values = 3 * n * n * n;
    let edges = 3 * (n - 1) * n * n;
    let per_point = 0.05 / points as f64;
    DeformRegularizerConfig::new()
        .with_l1_weight(per_point * values as f64)
        .with_smoothness_weight(per_point * edges as f64)
}

/// Where a run's templates come from (recorded in `config.json`; the samplers themselves are
/// given to [`train_deformnet`] inside the datasets).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum TemplateChoice {
    /// DeformNet's: one of the 5 shapes nearest in the retrieval embedding, same category,
    /// never the target; with `random_fraction` of the draws replaced by a random shape of the
    /// category. `index` names the retrieval run.
    Retrieval { index: String, random_fraction: f64 },
    /// The paper's "No Rtrv": any shape of the target's category.
    RandomSameCategory,
}

/// The point-set term of the training loss (the paper's Table 3 compares the two).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum PointLoss {
    /// Chamfer distance between the deformed template and the target (closed-form gradient).
    #[default]
    Chamfer,
    /// The paper's EMD loss: the distance of each deformed template point to the target point
    /// the exact EMD matched it with before deformation (a [`CorrespondenceStore`], solved
    /// once per pair).
    EmdCorrespondence,
}

impl PointLoss {
    fn is_chamfer(&self) -> bool {
        *self == PointLoss::Chamfer
    }
}

/// Everything a DeformNet run depends on besides its data and step count.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DeformTrainConfig {
    pub model: DeformNetConfig,
    pub regularizer: DeformRegularizerConfig,
    pub templates: TemplateChoice,
    /// Not written when Chamfer, so that runs recorded before the choice existed still resume.
    #[serde(default, skip_serializing_if = "PointLoss::is_chamfer")]
    pub loss: PointLoss,
    pub batch_size: usize,
    /// Adam's rate until `decay_step`, then `final_learning_rate` (the paper: 5e-4, 5e-5 after 20k).
    pub learning_rate: f64,
    pub final_learning_rate: f64,
    pub decay_step: usize,
    /// Adam's beta_1 ("momentum term of 0.95") and epsilon (TensorFlow's 1e-8, not burn's 1e-5).
    pub beta_1: f32,
    pub epsilon: f32,
    pub seed: u64,
    /// Training metrics are logged every this many steps.
    pub log_every: usize,
    /// Validation every this many steps (and at the end of the run); 0: only at the end.
    pub validate_every: usize,
    /// A checkpoint every this many steps (and at the end of each call); 0: only at the end.
    pub checkpoint_every: usize,
    /// Checkpoints kept besides the best.
    pub keep_last: usize,
    /// Consecutive steps with a non-finite loss that stop the run.
    pub max_bad_steps: usize,
}

impl DeformTrainConfig {
    /// The paper's settings for a run of `steps` steps: batch 16, Adam (0.95, 1e-8) at 5e-4 and
    /// 5e-5 after 20k steps, or after three quarters of a shorter run; lambda scaled as in
    /// [`paper_regularizer`] for 1024 points.
    pub fn paper(model: DeformNetConfig, templates: TemplateChoice, steps: usize) -> Self {
        let regularizer = paper_regularizer(1024, model.lattice_size);
        DeformTrainConfig {
            model,
            regularizer,
            templates,
            loss: PointLoss::Chamfer,
            batch_size: 16,
            learning_rate: 5e-4,
            final_learning_rate: 5e-5,
            decay_step: 20_000.min((steps * 3 / 4).max(1)),
            beta_1: 0.95,
            epsilon: 1e-8,
            seed: 0,
            log_every: 25,
            validate_every: 500,
            checkpoint_every: 500,
            keep_last: 3,
            max_bad_steps: 5,
        }
    }

    pub fn validate(&self) -> Result<()> {
        self.model.validate()?;
        self.regularizer.init()?;
        let bad = |m: String| Err(Error::InvalidArgument(format!("DeformTrainConfig: {m}")));
        if self.batch_size == 0 || self.decay_step == 0 || self.keep_last == 0 || self.max_bad_steps == 0 {
            return bad("batch_size, decay_step, keep_last and max_bad_steps must be at least 1".into());
        }
        let rates = [self.learning_rate, self.final_learning_rate];
        if !rates.iter().all(|r| r.is_finite() && *r > 0.0) {
            return bad(format!("learning rates must be positive, got {rates:?}"));
        }
        if let TemplateChoice::Retrieval { random_fraction, .. } = &self.templates
            && !(0.0..=1.0).contains(random_fraction)
        {
            return bad(format!("random_fraction must be in [0, 1], got {random_fraction}"));
        }
        Ok(())
    }

    fn optimizer(&self) -> ModuleOptimizer {
        AdamConfig::new().with_beta_1(self.beta_1).with_epsilon(self.epsilon).init()
    }

    fn scheduler(&self) -> Result<ModuleLrScheduler> {
        StepLrSchedulerConfig::new(self.learning_rate, self.decay_step)
            .with_gamma(self.final_learning_rate / self.learning_rate)
            .init()
            .map_err(|e| Error::InvalidArgument(format!("learning-rate schedule: {e}")))
    }
}

/// The training targets and, optionally, held-out shapes for validation (one fixed view and
/// template each).
pub struct TrainData {
    pub train: Arc<ShapeViewDataset>,
    pub validation: Option<Arc<ShapeViewDataset>>,
    /// Where [`PointLoss::EmdCorrespondence`] keeps its matchings (required by that loss).
    pub correspondences: Option<CorrespondenceStore>,
}

/// What one call of [`train_deformnet`] did.
#[derive(Debug, Clone)]
pub struct TrainReport {
    /// Steps of the run done so far.
    pub step: u64,
    /// Steps of this call whose loss was not finite (no update made).
    pub skipped_steps: usize,
    pub seconds: f64,
    pub last_validation: Option<Validation>,
    pub best: Option<BestMetric>,
}

/// One training record of `metrics.jsonl`: means over the last `log_every` steps.
#[derive(Debug, Serialize)]
struct TrainRecord {
    step: u64,
    kind: &'static str,
    loss: f64,
    chamfer: f64,
    /// The EMD term, when it is the loss (the Chamfer is then logged but not trained on).
    #[serde(skip_serializing_if = "Option::is_none")]
    emd: Option<f64>,
    l1: f64,
    smoothness: f64,
    learning_rate: f64,
    steps_per_second: f64,
}

/// The loss terms of one batch.
struct StepLoss {
    total: Tensor<1>,
    chamfer: Tensor<1>,
    emd: Option<Tensor<1>>,
    regularization: DeformRegularization,
}

/// Deforms the batch's templates by `model`'s offsets and measures them against the targets,
/// with the Chamfer loss, or with the EMD loss when `matching` (template point -> target point)
/// is given; the Chamfer distance is computed either way, for the log.
///
/// # Shapes
/// - the batch as [`ShapeViewBatch`] documents it; `matching`: `[B, N]`; every output `[1]`
fn step_loss(
    model: &DeformNet,
    batch: ShapeViewBatch,
    matching: Option<Tensor<2, Int>>,
    config: &DeformTrainConfig,
) -> Result<StepLoss> {
    let offsets = model.forward(batch.images, batch.template_voxels);
    // Diverged weights give non-finite offsets, which the losses refuse as bad input: report
    // them as a non-finite loss instead (still on the graph, so the backward pass runs), and
    // the loop skips the batch.
    let finite = offsets.clone().inner().is_nan().bool_or(offsets.clone().inner().is_inf()).any().bool_not();
    if !finite.into_scalar::<bool>() {
        let nan = offsets.sum().mul_scalar(f32::NAN);
        let regularization = DeformRegularization { l1: nan.clone(), smoothness: nan.clone(), total: nan.clone() };
        return Ok(StepLoss { total: nan.clone(), chamfer: nan.clone(), emd: matching.map(|_| nan), regularization });
    }
    let points = ffd_displace_grid(batch.template_points, batch.template_basis, offsets.clone())?;
    let chamfer = chamfer_distance(points.clone(), batch.target_points.clone(), &ChamferOptions::default())?
        .distance
        .reduced()?;
    let emd = matching.map(|m| emd_loss(points, batch.target_points, m, BatchReduction::Mean)).transpose()?;
    let regularization = config.regularizer.init()?.forward(offsets)?;
    let fit = emd.clone().unwrap_or_else(|| chamfer.clone());
    Ok(StepLoss { total: fit + regularization.total.clone(), chamfer, emd, regularization })
}

/// The figures of one step, read back to the host (weighted means over the devices' pieces).
#[derive(Debug, Clone, Copy, Default)]
struct StepFigures {
    loss: f64,
    chamfer: f64,
    emd: Option<f64>,
    l1: f64,
    smoothness: f64,
}

/// One data-parallel step's gradients and figures. The batch is split over `devices` (one
/// piece each, moved there; the EMD matchings are solved once, for the whole batch); a replica
/// of `model` forked to each device computes its piece's loss, weighted by the piece's share of
/// the batch, so that the summed gradients are those of the whole batch's mean loss. Every
/// forward is computed before any backward, and the figures are read back only after all
/// backward passes are queued, so that devices with queues of their own (GPUs) can overlap
/// their backward work; the forwards still wait on their device where the losses check their
/// inputs on the host (finite offsets and points).
fn data_parallel_step(
    model: &DeformNet,
    batch: ShapeViewBatch,
    devices: &[Device],
    correspondences: Option<&CorrespondenceStore>,
    config: &DeformTrainConfig,
    progress: &dyn Progress,
) -> Result<(Vec<(GradientsParams, Device)>, StepFigures)> {
    const OP: &str = "train_deformnet";
    let b = batch.len();
    let matching = correspondences.map(|c| c.matchings(&batch, progress)).transpose()?;
    let mut pieces = Vec::with_capacity(devices.len());
    let mut start = 0;
    for (piece, device) in batch.split(devices.len())?.into_iter().zip(devices) {
        let len = piece.len();
        let share = len as f64 / b as f64;
        let matching = matching.as_ref().map(|m| m.clone().narrow(0, start, len).to_device(device));
        start += len;
        let replica = model.clone().fork(device);
        let loss = step_loss(&replica, piece.to_device(device), matching, config)?;
        pieces.push((replica, loss, share, device.clone()));
    }
    let grads = pieces
        .iter()
        .map(|(replica, loss, share, device)| {
            (GradientsParams::from_grads(loss.total.clone().mul_scalar(*share).backward(), replica), device.clone())
        })
        .collect();
    let mut figures = StepFigures::default();
    for (_, loss, share, _) in &pieces {
        figures.loss += share * read_scalar(OP, loss.total.clone())?;
        figures.chamfer += share * read_scalar(OP, loss.chamfer.clone())?;
        if let Some(emd) = &loss.emd {
            *figures.emd.get_or_insert(0.0) += share * read_scalar(OP, emd.clone())?;
        }
        figures.l1 += share * read_scalar(OP, loss.regularization.l1.clone())?;
        figures.smoothness += share * read_scalar(OP, loss.regularization.smoothness.clone())?;
    }
    Ok((grads, figures))
}

/// Trains (or continues) the run in `run` up to `total_steps` steps, or less as `session` says,
/// and leaves a checkpoint at the last step it made.
///
/// With several `devices`, each step is data-parallel: the batch is split evenly, a replica of
/// the model on each device computes its piece's gradients, and burn-optim's `step_multi` sums
/// them, the same step as on one device up to float rounding. With a trunk using batch
/// normalization that equality does not hold: each piece normalizes with its own statistics,
/// and the replicas share the running statistics, which then take one momentum update per
/// device and step (use `group_norm` for several devices). The first device holds the model
/// between steps and is the one validation and checkpoints use.
///
/// Deterministic: the batch of step `s` depends only on the seeds and `s`, so a run resumed from
/// a checkpoint computes the same steps as one that never stopped. A step whose loss is not
/// finite is skipped with a warning (its batch still counts as consumed); `max_bad_steps` in a
/// row stop the run with an error, leaving the last good checkpoint.
///
/// # Errors
/// A fresh start in a folder that has checkpoints, a resume with another config (naming the
/// fields that differ) or without a usable checkpoint, data that fails to load, and the run
/// diverging.
pub fn train_deformnet(
    data: &TrainData,
    config: &DeformTrainConfig,
    total_steps: u64,
    run: &Path,
    session: Session,
    devices: &[Device],
    progress: &dyn Progress,
) -> Result<TrainReport> {
    config.validate()?;
    if devices.is_empty() {
        return Err(Error::InvalidArgument("train_deformnet needs at least one device".into()));
    }
    if devices.len() > config.batch_size {
        return Err(Error::InvalidArgument(format!(
            "a batch of {} cannot be split over {} devices",
            config.batch_size,
            devices.len()
        )));
    }
    let replica_devices: Vec<Device> = devices.iter().map(crate::backend::with_autodiff).collect();
    let correspondences = match (config.loss, &data.correspondences) {
        (PointLoss::EmdCorrespondence, None) => {
            return Err(Error::InvalidArgument(
                "the EMD loss needs a correspondence store (TrainData::correspondences)".into(),
            ));
        }
        (PointLoss::EmdCorrespondence, Some(store)) => Some(store),
        (PointLoss::Chamfer, _) => None,
    };
    let ad = replica_devices[0].clone();
    let plain = ad.clone().inner();
    let store = CheckpointStore::new(run, config.keep_last)?;
    let has_checkpoints = !store.steps()?.is_empty();
    if session.start == Start::Fresh && has_checkpoints {
        return Err(Error::InvalidArgument(format!(
            "{} already holds a training run; resume it or choose another folder",
            run.display()
        )));
    }
    std::fs::create_dir_all(run).map_err(|e| Error::io(run, e))?;
    record_config(run, config)?;

    let model = crate::backend::init_seeded(&ad, config.seed, || config.model.init(&ad))?;
    let fresh = (model, config.optimizer(), config.scheduler()?);
    let (mut model, mut optimizer, mut scheduler, mut state) = match session.start {
        Start::Fresh => {
            let rng = ChaCha8Rng::seed_from_u64(config.seed);
            let state = LoopState { step: 0, rng: RngState::capture(&rng), data_position: 0, best: None };
            (fresh.0, fresh.1, fresh.2, state)
        }
        Start::Resume => {
            let r = store.load_latest(fresh.0, fresh.1, Some(fresh.2), progress)?.ok_or_else(|| {
                Error::InvalidArgument(format!("{} has no checkpoint to resume from", store.dir().display()))
            })?;
            let scheduler = r.scheduler.ok_or_else(|| Error::InvalidArgument("no schedule restored".into()))?;
            (r.model, r.optimizer, scheduler, r.state)
        }
    };
    let metrics = MetricsLog::open(run, state.step)?;

    let b = config.batch_size;
    let loader_config = LoaderConfig { batch_size: b, shuffle: true, seed: config.seed, drop_last: true, prefetch: 2 };
    let loader = ShapeViewLoader::new(Arc::clone(&data.train), loader_config)?;
    let per_epoch = loader.num_batches() as u64;
    if per_epoch == 0 {
        return Err(Error::InvalidArgument(format!(
            "{} training shapes do not fill one batch of {b}",
            data.train.len()
        )));
    }

    let started = Instant::now();
    let end = session.max_steps.map_or(total_steps, |m| total_steps.min(state.step + m as u64));
    let mut report =
        TrainReport { step: state.step, skipped_steps: 0, seconds: 0.0, last_validation: None, best: state.best };
    progress.start("train", end.saturating_sub(state.step));
    let mut window = Window::default();
    let mut bad_in_a_row = 0;
    let mut last_saved = state.step;
    'epochs: while state.step < end {
        let (epoch, first) = (state.step / per_epoch, (state.step % per_epoch) as usize);
        for batch in loader.epoch_from(epoch, first, &ad) {
            let batch = batch?;
            let lr = scheduler.step();
            let rate = lr.base();
            let (grads, figures) =
                data_parallel_step(&model, batch, &replica_devices, correspondences, config, progress)?;
            let value = figures.loss;
            state.step += 1;
            state.data_position = state.step * b as u64;
            if value.is_finite() {
                bad_in_a_row = 0;
                window.add(&figures);
                // step_multi updates each parameter on the device that summed its gradients;
                // the model comes back to the first device for validation and checkpoints.
                model = optimizer.step_multi(lr, model, MultiGradientsParams { grads }).fork(&ad);
            } else {
                bad_in_a_row += 1;
                report.skipped_steps += 1;
                progress.warn(&format!("step {}: the loss is {value}; the batch is skipped", state.step));
                if bad_in_a_row >= config.max_bad_steps {
                    progress.finish();
                    return Err(Error::InvalidArgument(format!(
                        "training diverged: {bad_in_a_row} steps in a row with a non-finite loss (up to step {}); \
                         the last good checkpoint is kept in {} (try a lower learning rate)",
                        state.step,
                        store.dir().display()
                    )));
                }
            }
            progress.advance(1);
            let done = state.step >= end || session.max_seconds.is_some_and(|s| started.elapsed().as_secs_f64() >= s);
            if state.step % config.log_every.max(1) as u64 == 0 || done {
                if let Some(r) = window.take(state.step, rate) {
                    progress.status(&format!("loss {:.5} (chamfer {:.5}) lr {rate:.1e}", r.loss, r.chamfer));
                    metrics.append(&r)?;
                }
            }
            let validate_now = config.validate_every > 0 && state.step % config.validate_every as u64 == 0;
            if let Some(v) = data.validation.as_ref().filter(|_| validate_now || (done && state.step >= total_steps)) {
                let result = validate(&model.valid(), v, b, &plain)?;
                metrics.append(&result.record(state.step))?;
                progress.status(&format!(
                    "validation chamfer {:.5} vs template {:.5} ({:.3}x)",
                    result.chamfer, result.template_chamfer, result.ratio
                ));
                if state.best.is_none_or(|best| result.chamfer < best.value) {
                    state.best = Some(BestMetric { step: state.step, value: result.chamfer });
                }
                report.last_validation = Some(result);
            }
            // Every validated step is saved too, so that the best one has a checkpoint.
            let checkpoint_now = (config.checkpoint_every > 0 && state.step % config.checkpoint_every as u64 == 0)
                || (validate_now && data.validation.is_some());
            if checkpoint_now || done {
                store.save(&model, &optimizer, Some(&scheduler), &state)?;
                last_saved = state.step;
            }
            if done {
                break 'epochs;
            }
        }
    }
    if last_saved != state.step {
        store.save(&model, &optimizer, Some(&scheduler), &state)?;
    }
    progress.finish();
    report.step = state.step;
    report.best = state.best;
    report.seconds = started.elapsed().as_secs_f64();
    Ok(report)
}

/// Running sums of the training figures between two log records.
#[derive(Default)]
struct Window {
    steps: usize,
    loss: f64,
    chamfer: f64,
    emd: Option<f64>,
    l1: f64,
    smoothness: f64,
    since: Option<Instant>,
}

impl Window {
    fn add(&mut self, figures: &StepFigures) {
        self.since.get_or_insert_with(Instant::now);
        self.steps += 1;
        self.loss += figures.loss;
        self.chamfer += figures.chamfer;
        if let Some(emd) = figures.emd {
            *self.emd.get_or_insert(0.0) += emd;
        }
        self.l1 += figures.l1;
        self.smoothness += figures.smoothness;
    }

    fn take(&mut self, step: u64, lr: f64) -> Option<TrainRecord> {
        if self.steps == 0 {
            return None;
        }
        let n = self.steps as f64;
        let elapsed = self.since.map_or(0.0, |t| t.elapsed().as_secs_f64());
        let r = TrainRecord {
            step,
            kind: "train",
            loss: self.loss / n,
            chamfer: self.chamfer / n,
            emd: self.emd.map(|e| e / n),
            l1: self.l1 / n,
            smoothness: self.smoothness / n,
            learning_rate: lr,
            steps_per_second: if elapsed > 0.0 { n / elapsed } else { 0.0 },
        };
        *self = Window::default();
        Some(r)
    }
}

/// The [`DeformTrainConfig`] a run was started with (its `config.json`), validated.
pub fn read_run_config(run: &Path) -> Result<DeformTrainConfig> {
    let path = run.join(super::run_dir::CONFIG_FILE);
    let config: DeformTrainConfig = crate::io::read_json(&path, "a DeformNet training config")?;
    config.validate().map_err(|e| e.in_file(&path))?;
    Ok(config)
}

/// The model of a run's checkpoint (`step`, or the best one, else the newest) with the run's config.
///
/// # Errors
/// A missing or foreign `config.json`, no checkpoint, or weights that do not fit the config.
pub fn load_trained(run: &Path, step: Option<u64>, device: &Device) -> Result<(DeformNet, DeformTrainConfig, u64)> {
    let config = read_run_config(run)?;
    let store = CheckpointStore::new(run, config.keep_last)?;
    let steps = store.steps()?;
    let chosen = match step {
        Some(s) => s,
        None => {
            let best = store.best_step()?;
            best.or(steps.last().copied())
                .ok_or_else(|| Error::InvalidArgument(format!("{} holds no checkpoint", store.dir().display())))?
        }
    };
    let model = store.load_model(chosen, config.model.init(device)?)?;
    Ok((model, config, chosen))
}

#[cfg(test)]
#[path = "deformnet_tests.rs"]
mod tests;
