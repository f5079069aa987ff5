//! Training DeformNet end to end through the FFD layer (paper, sections 3 and 4): the network
//! predicts control-point offsets for an (image, template) pair, the template's points are
//! deformed, and the loss is the Chamfer distance to the target's points plus the offset
//! regularizers ([`DeformationLoss`]). burn's Adam and step schedule, on the shared [`drive`]
//! loop, which owns the run folder: `config.json` (the [`DeformTrainConfig`], checked on
//! resume), `metrics.jsonl` (training and validation records) and `checkpoints/`.

use std::path::Path;
use std::sync::Arc;

use burn::lr_scheduler::module_lr_scheduler::ModuleLrScheduler;
use burn::lr_scheduler::step::StepLrSchedulerConfig;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use serde::{Deserialize, Serialize};

use super::correspondences::CorrespondenceStore;
use super::driver::{RunPolicy, RunReport, Schedule, StepFigures, StepOutcome, TrainTask, ValidationFigures, drive};
use super::validate::{Validation, validate};
use super::{CheckpointStore, Session};
use crate::data::batch::{EpochBatches, LoaderConfig, ShapeViewBatch, ShapeViewDataset, ShapeViewLoader};
pub use crate::model::PointLoss;
use crate::model::{DeformNet, DeformNetConfig, DeformationLoss, DeformationTerms};
use crate::ops::ffd::ffd_displace_grid;
use crate::ops::host::read_scalar;
use crate::ops::regularize::DeformRegularizerConfig;
use crate::progress::Progress;
use crate::{CheckpointProblem, Error, Result};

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
    Retrieval {
        /// The retrieval run (its index and embedding network).
        index: std::path::PathBuf,
        /// The share of draws replaced by a random same-category shape, in `[0, 1]`.
        random_fraction: f64,
    },
    /// The paper's "No Rtrv": any shape of the target's category.
    RandomSameCategory,
}

/// Everything a DeformNet run depends on besides its data and step count.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DeformTrainConfig {
    /// The network's architecture.
    pub model: DeformNetConfig,
    /// Weights of the offset regularizers.
    pub regularizer: DeformRegularizerConfig,
    /// Where the run's templates come from.
    pub templates: TemplateChoice,
    /// Not written when Chamfer, so that runs recorded before the choice existed still resume.
    #[serde(default, skip_serializing_if = "PointLoss::is_chamfer")]
    pub loss: PointLoss,
    /// Images per step (split over the devices).
    pub batch_size: usize,
    /// Adam's rate until `decay_step`, then `final_learning_rate` (the paper: 5e-4, 5e-5 after 20k).
    pub learning_rate: f64,
    /// Adam's rate from `decay_step` on.
    pub final_learning_rate: f64,
    /// The step the learning rate drops to `final_learning_rate` at.
    pub decay_step: usize,
    /// Adam's beta_1 ("momentum term of 0.95") and epsilon (TensorFlow's 1e-8, not burn's 1e-5).
    pub beta_1: f32,
    /// Adam's epsilon.
    pub epsilon: f32,
    /// The run's seed (model initialization, the data's shuffle and draws).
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

    /// Checks the config before a run: the model's, the regularizer's and the training settings.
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

    /// Adam with this config's beta_1 and epsilon (what training and the benchmarks step with).
    pub fn optimizer(&self) -> ModuleOptimizer {
        AdamConfig::new().with_beta_1(self.beta_1).with_epsilon(self.epsilon).init()
    }

    /// The training loss: the `loss` field's point-set term plus the `regularizer`.
    ///
    /// # Errors
    /// Regularizer weights that are negative or not finite.
    pub fn training_loss(&self) -> Result<DeformationLoss> {
        DeformationLoss::new(self.loss, &self.regularizer)
    }

    fn policy(&self) -> RunPolicy {
        RunPolicy {
            seed: self.seed,
            log_every: self.log_every,
            validate_every: self.validate_every,
            checkpoint_every: self.checkpoint_every,
            keep_last: self.keep_last,
            max_bad_steps: self.max_bad_steps,
        }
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
    /// The training targets, each with its view and template draws.
    pub train: Arc<ShapeViewDataset>,
    /// Held-out targets for validation, if any.
    pub validation: Option<Arc<ShapeViewDataset>>,
    /// Where [`PointLoss::EmdCorrespondence`] keeps its matchings (required by that loss).
    pub correspondences: Option<CorrespondenceStore>,
}

/// What one call of [`train_deformnet`] did.
pub type TrainReport = RunReport<Validation>;

/// The figures of one step, read back to the host (weighted means over the devices' pieces),
/// and of a `train` record of `metrics.jsonl` (means over `log_every` steps).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct DeformFigures {
    /// The training loss: the point-set term plus the weighted regularizers.
    pub loss: f64,
    /// The Chamfer term.
    pub chamfer: f64,
    /// The EMD term, when it is the loss (the Chamfer is then logged but not trained on).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub emd: Option<f64>,
    /// The unweighted mean absolute offset.
    pub l1: f64,
    /// The unweighted smoothness term (squared differences of neighbour offsets).
    pub smoothness: f64,
}

impl StepFigures for DeformFigures {
    fn loss(&self) -> f64 {
        self.loss
    }

    fn accumulate(&mut self, other: &Self) {
        self.loss += other.loss;
        self.chamfer += other.chamfer;
        if let Some(emd) = other.emd {
            *self.emd.get_or_insert(0.0) += emd;
        }
        self.l1 += other.l1;
        self.smoothness += other.smoothness;
    }

    fn divide(&mut self, n: f64) {
        self.loss /= n;
        self.chamfer /= n;
        self.emd = self.emd.map(|e| e / n);
        self.l1 /= n;
        self.smoothness /= n;
    }

    fn status(&self) -> String {
        format!("loss {:.5} (chamfer {:.5})", self.loss, self.chamfer)
    }
}

impl ValidationFigures for Validation {
    fn figure(&self) -> f64 {
        self.chamfer
    }

    fn status(&self) -> String {
        format!("validation chamfer {:.5} vs template {:.5} ({:.3}x)", self.chamfer, self.template_chamfer, self.ratio)
    }
}

/// The loss terms of one batch. Diverged weights give non-finite offsets, which the losses
/// refuse as bad input: they are reported as a non-finite loss instead (still on the graph, so
/// the backward pass runs), and the driver skips the batch.
///
/// # Shapes
/// - the batch as [`ShapeViewBatch`] documents it; `matching`: `[B, N]`; every output `[1]`
fn step_loss(
    model: &DeformNet,
    batch: ShapeViewBatch,
    matching: Option<Tensor<2, Int>>,
    loss: &DeformationLoss,
) -> Result<DeformationTerms> {
    let offsets = model.forward(batch.images, batch.template_voxels);
    let finite = offsets.clone().inner().is_nan().bool_or(offsets.clone().inner().is_inf()).any().bool_not();
    if !finite.into_scalar::<bool>() {
        let nan = offsets.sum().mul_scalar(f32::NAN);
        let regularization = crate::ops::regularize::DeformRegularization {
            l1: nan.clone(),
            smoothness: nan.clone(),
            total: nan.clone(),
        };
        return Ok(DeformationTerms {
            total: nan.clone(),
            chamfer: nan.clone(),
            emd: matching.map(|_| nan),
            regularization: Some(regularization),
        });
    }
    let points = ffd_displace_grid(batch.template_points, batch.template_basis, offsets.clone())?;
    loss.forward(points, offsets, batch.target_points, matching)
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
    loss: &DeformationLoss,
    progress: &dyn Progress,
) -> Result<StepOutcome<DeformFigures>> {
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
        let terms = step_loss(&replica, piece.to_device(device), matching, loss)?;
        pieces.push((replica, terms, share, device.clone()));
    }
    let grads = pieces
        .iter()
        .map(|(replica, terms, share, device)| {
            (GradientsParams::from_grads(terms.total.clone().mul_scalar(*share).backward(), replica), device.clone())
        })
        .collect();
    let mut figures = DeformFigures::default();
    for (_, terms, share, _) in &pieces {
        figures.loss += share * read_scalar(OP, terms.total.clone())?;
        figures.chamfer += share * read_scalar(OP, terms.chamfer.clone())?;
        if let Some(emd) = &terms.emd {
            *figures.emd.get_or_insert(0.0) += share * read_scalar(OP, emd.clone())?;
        }
        if let Some(r) = &terms.regularization {
            figures.l1 += share * read_scalar(OP, r.l1.clone())?;
            figures.smoothness += share * read_scalar(OP, r.smoothness.clone())?;
        }
    }
    Ok(StepOutcome { grads, figures })
}

/// DeformNet's part of a run: its batches, loss and validation.
struct DeformTask<'a> {
    data: &'a TrainData,
    config: &'a DeformTrainConfig,
    loss: DeformationLoss,
    /// The autodiff replicas' devices; the first holds the model between steps.
    devices: Vec<Device>,
    loader: ShapeViewLoader,
    per_epoch: u64,
    /// The batches of the current epoch and the step the next of them serves.
    batches: Option<(u64, EpochBatches)>,
}

impl<'a> DeformTask<'a> {
    fn new(data: &'a TrainData, config: &'a DeformTrainConfig, devices: &[Device]) -> Result<Self> {
        config.validate()?;
        if devices.is_empty() {
            return Err(Error::InvalidArgument("train_deformnet needs at least one device".into()));
        }
        let b = config.batch_size;
        if devices.len() > b {
            let n = devices.len();
            return Err(Error::InvalidArgument(format!("a batch of {b} cannot be split over {n} devices")));
        }
        if config.loss == PointLoss::EmdCorrespondence && data.correspondences.is_none() {
            return Err(Error::InvalidArgument(
                "the EMD loss needs a correspondence store (TrainData::correspondences)".into(),
            ));
        }
        let loader_config =
            LoaderConfig { batch_size: b, shuffle: true, seed: config.seed, drop_last: true, prefetch: 2 };
        let loader = ShapeViewLoader::new(Arc::clone(&data.train), loader_config)?;
        let per_epoch = loader.num_batches() as u64;
        if per_epoch == 0 {
            let n = data.train.len();
            return Err(Error::InvalidArgument(format!("{n} training shapes do not fill one batch of {b}")));
        }
        let devices = devices.iter().map(crate::backend::with_autodiff).collect();
        Ok(DeformTask { data, config, loss: config.training_loss()?, devices, loader, per_epoch, batches: None })
    }

    /// The batch of the 0-based `step`: the epoch's order from the seeds, continued from the
    /// running epoch when it serves that step.
    fn batch(&mut self, step: u64) -> Result<ShapeViewBatch> {
        let (epoch, first) = (step / self.per_epoch, step % self.per_epoch);
        let (next, batches) = match &mut self.batches {
            Some((next, batches)) if *next == step && first != 0 => (next, batches),
            slot => {
                let (next, batches) =
                    slot.insert((step, self.loader.epoch_from(epoch, first as usize, &self.devices[0])));
                (next, batches)
            }
        };
        *next += 1;
        batches.next().unwrap_or_else(|| Err(Error::InvalidArgument(format!("epoch {epoch} ended before step {step}"))))
    }
}

impl TrainTask for DeformTask<'_> {
    type Model = DeformNet;
    type Config = DeformTrainConfig;
    type Figures = DeformFigures;
    type Validation = Validation;

    fn config(&self) -> &DeformTrainConfig {
        self.config
    }

    fn policy(&self) -> RunPolicy {
        self.config.policy()
    }

    fn device(&self) -> &Device {
        &self.devices[0]
    }

    fn init_model(&self, device: &Device) -> Result<DeformNet> {
        self.config.model.init(device)
    }

    fn optimizer(&self) -> ModuleOptimizer {
        self.config.optimizer()
    }

    fn schedule(&self) -> Result<Schedule> {
        Ok(Schedule::Scheduler(self.config.scheduler()?))
    }

    fn data_position(&self, step: u64) -> u64 {
        step * self.config.batch_size as u64
    }

    fn step(&mut self, model: &DeformNet, step: u64, progress: &dyn Progress) -> Result<StepOutcome<DeformFigures>> {
        let batch = self.batch(step)?;
        data_parallel_step(model, batch, &self.devices, self.data.correspondences.as_ref(), &self.loss, progress)
    }

    fn validate(&mut self, model: &DeformNet, _step: u64) -> Result<Option<Validation>> {
        let Some(v) = &self.data.validation else { return Ok(None) };
        let plain = self.devices[0].clone().inner();
        validate(&model.valid(), v, self.config.batch_size, &plain).map(Some)
    }
}

/// Trains (or continues) the run in `run` up to `total_steps` steps, or less as `session` says,
/// and leaves a checkpoint at the last step it made (the rules of [`drive`]).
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
/// a checkpoint computes the same steps as one that never stopped.
///
/// # Errors
/// Those of [`drive`], an invalid config, and data that fails to load.
pub fn train_deformnet(
    data: &TrainData,
    config: &DeformTrainConfig,
    total_steps: u64,
    run: &Path,
    session: Session,
    devices: &[Device],
    progress: &dyn Progress,
) -> Result<TrainReport> {
    let mut task = DeformTask::new(data, config, devices)?;
    drive(&mut task, total_steps, run, session, progress)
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
            best.or(steps.last().copied()).ok_or_else(|| Error::Checkpoint {
                path: store.dir().to_path_buf(),
                problem: CheckpointProblem::Missing,
            })?
        }
    };
    let model = store.load_model(chosen, config.model.init(device)?)?;
    Ok((model, config, chosen))
}

#[cfg(test)]
#[path = "deformnet_tests.rs"]
mod tests;
