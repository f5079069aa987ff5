//! The one training driver. It owns a run folder's rules and the step loop; a [`TrainTask`]
//! (DeformNet, the retrieval embedding) brings only what is its own: the model, a step's loss and
//! gradients, a validation, and any files it keeps beside its checkpoints.
//!
//! The rules, the same for every task:
//! - **Fresh or resume.** A fresh start refuses a folder that holds a run
//!   ([`Error::AlreadyExists`]). Both record the task's config in `config.json` and, on resume,
//!   check it field by field ([`record_config`](super::record_config)). A resume loads the newest checkpoint that loads,
//!   falling back past damaged ones ([`CheckpointStore::load_latest`]).
//! - **The metrics log** (`metrics.jsonl`): a `train` record of the mean figures every `log_every`
//!   steps and a `validation` record per validation, cut back to the resumed step on resume.
//! - **Non-finite losses.** Such a step's batch is skipped with a warning (it still counts as
//!   consumed, so resume stays exact); `max_bad_steps` in a row stop the run with
//!   [`Error::Diverged`], keeping the last good checkpoint.
//! - **Timing.** Validation every `validate_every` steps and when the run reaches its total; a
//!   checkpoint every `checkpoint_every` steps, at every validation (so that the best step has
//!   one) and at the end of each call. A [`Session`] stops a call early, after a step count or
//!   time budget, with a checkpoint.
//! - **Exactness.** Every step's randomness is the task's function of `(seed, step)`, so a run
//!   resumed from a checkpoint computes the same steps as one that never stopped.

use std::path::Path;
use std::time::Instant;

use burn::lr_scheduler::module_lr_scheduler::ModuleLearningRate;
use burn::lr_scheduler::module_lr_scheduler::ModuleLrScheduler;
use burn::module::Module;
use burn::optim::{GradientsParams, ModuleOptimizer, MultiGradientsParams};
use burn::tensor::Device;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::run_dir::record_config_allowing;
use super::{BestMetric, CheckpointStore, LoopState, MetricsLog, RngState, Session, Start};
use crate::progress::Progress;
use crate::{CheckpointProblem, Error, Result};

/// When a run validates, checkpoints and logs, and how it treats non-finite losses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunPolicy {
    /// The seed of the run (model initialization; recorded in each checkpoint).
    pub seed: u64,
    /// A `train` record every this many steps (and at the end of each call).
    pub log_every: usize,
    /// Validation every this many steps (and when the run reaches its total); 0: only then.
    pub validate_every: usize,
    /// A checkpoint every this many steps (and at the end of each call); 0: only then.
    pub checkpoint_every: usize,
    /// Checkpoints kept besides the best.
    pub keep_last: usize,
    /// Consecutive steps with a non-finite loss that stop the run.
    pub max_bad_steps: usize,
}

/// Where a step's learning rate comes from.
pub enum Schedule {
    /// burn's scheduler, stepped once per step; its state is checkpointed.
    Scheduler(ModuleLrScheduler),
    /// A rate computed from the 0-based step alone (nothing to checkpoint).
    OfStep(Box<dyn Fn(u64) -> f64 + Send>),
}

impl Schedule {
    fn next(&mut self, step: u64) -> (ModuleLearningRate, f64) {
        match self {
            Schedule::Scheduler(s) => {
                let lr = s.step();
                let base = lr.base();
                (lr, base)
            }
            Schedule::OfStep(f) => {
                let rate = f(step);
                (rate.into(), rate)
            }
        }
    }

    fn scheduler(&self) -> Option<&ModuleLrScheduler> {
        match self {
            Schedule::Scheduler(s) => Some(s),
            Schedule::OfStep(_) => None,
        }
    }
}

/// The figures of one step that the `train` records average (a struct of `f64`s serialized
/// flat into the record).
pub trait StepFigures: Serialize + Default + Clone {
    /// The value the non-finite policy looks at.
    fn loss(&self) -> f64;
    /// Adds `other` into `self`, field by field (absent optional fields count as absent).
    fn accumulate(&mut self, other: &Self);
    /// Divides every field by `n` (turns a sum of `n` steps into their mean).
    fn divide(&mut self, n: f64);
    /// A short line for the progress display.
    fn status(&self) -> String;
}

/// The result of one validation pass.
pub trait ValidationFigures: Serialize + Clone {
    /// The figure the best checkpoint is chosen by: lower is better.
    fn figure(&self) -> f64;
    /// A short line for the progress display.
    fn status(&self) -> String;
}

/// One step's gradients, one entry per device the batch was split over, and its figures.
pub struct StepOutcome<F> {
    /// The step's gradients, each with the device that computed them.
    pub grads: Vec<(GradientsParams, Device)>,
    /// The step's figures, averaged into the `train` records.
    pub figures: F,
}

/// What a training task brings to the [`drive`] loop.
pub trait TrainTask {
    /// The trained module, on the autodiff device.
    type Model: Module;
    /// The config recorded in `config.json`.
    type Config: Serialize;
    /// The figures of one step.
    type Figures: StepFigures;
    /// The figures of one validation pass.
    type Validation: ValidationFigures;
    /// Top-level fields of [`Self::Config`] that a resumed run may change (the total step count of
    /// a schedule that depends on it); any other difference refuses the resume.
    const RESUME_MAY_CHANGE: &'static [&'static str] = &[];

    /// The task's config (recorded in `config.json`, checked on resume).
    fn config(&self) -> &Self::Config;
    /// When the run validates, checkpoints and logs.
    fn policy(&self) -> RunPolicy;
    /// The device the model lives on between steps (autodiff), and validates and checkpoints on.
    fn device(&self) -> &Device;
    /// A freshly initialized model on `device` (seeded by the driver with the policy's seed).
    fn init_model(&self, device: &Device) -> Result<Self::Model>;
    /// The optimizer, fresh (a resume loads its state from the checkpoint).
    fn optimizer(&self) -> ModuleOptimizer;
    /// The learning-rate schedule, from step 0 (a resume restores a scheduler's state).
    fn schedule(&self) -> Result<Schedule>;
    /// Items of the data stream consumed after `step` steps (recorded in the checkpoint).
    fn data_position(&self, _step: u64) -> u64 {
        0
    }
    /// The loss of the 0-based step `step` and its gradients; no update.
    fn step(&mut self, model: &Self::Model, step: u64, progress: &dyn Progress) -> Result<StepOutcome<Self::Figures>>;
    /// A validation pass after `step` steps; `None` when the task has no held-out data.
    fn validate(&mut self, model: &Self::Model, step: u64) -> Result<Option<Self::Validation>>;
    /// Whether the folder holds a run in a form older than `checkpoints/` (a fresh start refuses it).
    fn holds_legacy_run(&self, _run: &Path) -> bool {
        false
    }
    /// A run folder written before `checkpoints/` existed: its model, optimizer and step.
    fn restore_legacy(
        &self,
        _run: &Path,
        _model: Self::Model,
        _optimizer: ModuleOptimizer,
    ) -> Result<Option<(Self::Model, ModuleOptimizer, u64)>> {
        Ok(None)
    }
    /// Called once a resume has restored the model of `step`.
    fn resumed(&mut self, _run: &Path, _model: &Self::Model, _step: u64, _progress: &dyn Progress) -> Result<()> {
        Ok(())
    }
    /// Called after each checkpoint: files the task keeps beside it.
    fn checkpointed(&mut self, _run: &Path, _model: &Self::Model, _state: &LoopState) -> Result<()> {
        Ok(())
    }
}

/// What one call of [`drive`] did.
#[derive(Debug, Clone)]
pub struct RunReport<V> {
    /// Steps of the run done so far.
    pub step: u64,
    /// Steps of this call whose loss was not finite (no update made).
    pub skipped_steps: usize,
    /// Wall time of this call, in seconds.
    pub seconds: f64,
    /// The last validation of this call, if it validated.
    pub last_validation: Option<V>,
    /// The best validation figure of the run so far, with its step.
    pub best: Option<BestMetric>,
}

/// The kind of a `metrics.jsonl` record, serialized as `"train"` or `"validation"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RecordKind {
    /// A `train` record: the mean step figures since the last one.
    Train,
    /// A `validation` record: one validation pass.
    Validation,
}

#[derive(Serialize)]
struct Record<'a, T: Serialize> {
    step: u64,
    kind: RecordKind,
    #[serde(flatten)]
    figures: &'a T,
    #[serde(skip_serializing_if = "Option::is_none")]
    learning_rate: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    steps_per_second: Option<f64>,
}

/// Trains (or continues) the run in `run` up to `total_steps` steps, or less as `session` says,
/// and leaves a checkpoint at the last step it made. See the module's documentation for the rules.
///
/// # Errors
/// [`Error::AlreadyExists`] for a fresh start in a folder holding a run; [`Error::Checkpoint`]
/// for a resume with another config or without a usable checkpoint; [`Error::Diverged`]; and
/// whatever the task's steps and validation fail with.
pub fn drive<T: TrainTask>(
    task: &mut T,
    total_steps: u64,
    run: &Path,
    session: Session,
    progress: &dyn Progress,
) -> Result<RunReport<T::Validation>> {
    let policy = task.policy();
    let store = CheckpointStore::new(run, policy.keep_last)?;
    open_run_folder(task, run, &store, session.start)?;
    let (mut model, mut optimizer, mut schedule, mut state) = start(task, run, &store, session.start, progress)?;
    let metrics = MetricsLog::open(run, state.step)?;

    let started = Instant::now();
    let end = session.max_steps.map_or(total_steps, |m| total_steps.min(state.step + m as u64));
    let mut report =
        RunReport { step: state.step, skipped_steps: 0, seconds: 0.0, last_validation: None, best: state.best };
    progress.start("train", end.saturating_sub(state.step));
    let mut window = Window::<T::Figures>::default();
    let mut bad_in_a_row = 0;
    let mut last_saved = state.step;
    while state.step < end {
        let (lr, rate) = schedule.next(state.step);
        let outcome = task.step(&model, state.step, progress)?;
        state.step += 1;
        state.data_position = task.data_position(state.step);
        let value = outcome.figures.loss();
        if value.is_finite() {
            bad_in_a_row = 0;
            window.add(&outcome.figures);
            // step_multi updates each parameter on the device that summed its gradients; the
            // model comes back to the first device for validation and checkpoints.
            model = optimizer.step_multi(lr, model, MultiGradientsParams { grads: outcome.grads }).fork(task.device());
        } else {
            bad_in_a_row += 1;
            report.skipped_steps += 1;
            progress.warn(&format!("step {}: the loss is {value}; the batch is skipped", state.step));
            if bad_in_a_row >= policy.max_bad_steps {
                progress.finish();
                let checkpoints = store.dir().to_path_buf();
                return Err(Error::Diverged { step: state.step, bad_steps: bad_in_a_row, checkpoints });
            }
        }
        progress.advance(1);
        let done = state.step >= end || session.max_seconds.is_some_and(|s| started.elapsed().as_secs_f64() >= s);
        if state.step % policy.log_every.max(1) as u64 == 0 || done {
            log_train(&mut window, state.step, rate, &metrics, progress)?;
        }
        let validate_now = policy.validate_every > 0 && state.step % policy.validate_every as u64 == 0;
        let at_total = done && state.step >= total_steps;
        let validated = if validate_now || at_total {
            validate_and_record(task, &model, &mut state, &metrics, &mut report, progress)?
        } else {
            false
        };
        // A scheduled validation gets its checkpoint (so that the best step has one).
        let validated = validated && validate_now;
        let checkpoint_now = policy.checkpoint_every > 0 && state.step % policy.checkpoint_every as u64 == 0;
        if checkpoint_now || validated || done {
            save(task, run, &store, (&model, &optimizer, &schedule), &state)?;
            last_saved = state.step;
        }
        if done {
            break;
        }
    }
    if last_saved != state.step {
        save(task, run, &store, (&model, &optimizer, &schedule), &state)?;
    }
    progress.finish();
    report.step = state.step;
    report.best = state.best;
    report.seconds = started.elapsed().as_secs_f64();
    Ok(report)
}

/// Refuses a fresh start in a folder holding a run, creates the folder, and records (or checks)
/// the task's config.
fn open_run_folder<T: TrainTask>(task: &T, run: &Path, store: &CheckpointStore, start: Start) -> Result<()> {
    if start == Start::Fresh && (!store.steps()?.is_empty() || task.holds_legacy_run(run)) {
        return Err(Error::AlreadyExists { dir: run.to_path_buf(), what: "a training run" });
    }
    std::fs::create_dir_all(run).map_err(|e| Error::io(run, e))?;
    record_config_allowing(run, task.config(), T::RESUME_MAY_CHANGE)
}

/// Appends the `train` record of the steps since the last one (none after no finite step).
fn log_train<F: StepFigures>(
    window: &mut Window<F>,
    step: u64,
    rate: f64,
    metrics: &MetricsLog,
    progress: &dyn Progress,
) -> Result<()> {
    let Some((figures, per_second)) = window.take() else { return Ok(()) };
    progress.status(&format!("{} lr {rate:.1e}", figures.status()));
    let kind = RecordKind::Train;
    let record =
        Record { step, kind, figures: &figures, learning_rate: Some(rate), steps_per_second: Some(per_second) };
    metrics.append(&record)
}

/// Runs the task's validation after `state.step` steps, records it and keeps the best figure;
/// whether the task validated (it has held-out data).
fn validate_and_record<T: TrainTask>(
    task: &mut T,
    model: &T::Model,
    state: &mut LoopState,
    metrics: &MetricsLog,
    report: &mut RunReport<T::Validation>,
    progress: &dyn Progress,
) -> Result<bool> {
    let Some(v) = task.validate(model, state.step)? else { return Ok(false) };
    let kind = RecordKind::Validation;
    metrics.append(&Record { step: state.step, kind, figures: &v, learning_rate: None, steps_per_second: None })?;
    progress.status(&v.status());
    if state.best.is_none_or(|best| v.figure() < best.value) {
        state.best = Some(BestMetric { step: state.step, value: v.figure() });
    }
    report.last_validation = Some(v);
    Ok(true)
}

type Started<M> = (M, ModuleOptimizer, Schedule, LoopState);

/// The model, optimizer, schedule and loop state a call starts from.
fn start<T: TrainTask>(
    task: &mut T,
    run: &Path,
    store: &CheckpointStore,
    start: Start,
    progress: &dyn Progress,
) -> Result<Started<T::Model>> {
    let policy = task.policy();
    let device = task.device().clone();
    let model = crate::backend::init_seeded(&device, policy.seed, || task.init_model(&device))?;
    let (optimizer, schedule) = (task.optimizer(), task.schedule()?);
    let fresh_state = |step: u64| LoopState {
        step,
        rng: RngState::capture(&ChaCha8Rng::seed_from_u64(policy.seed)),
        data_position: task.data_position(step),
        best: None,
    };
    if start == Start::Fresh {
        let state = fresh_state(0);
        return Ok((model, optimizer, schedule, state));
    }
    let (scheduler, of_step) = match schedule {
        Schedule::Scheduler(s) => (Some(s), None),
        Schedule::OfStep(f) => (None, Some(f)),
    };
    let restored = store.load_latest(model.clone(), optimizer.clone(), scheduler, progress)?;
    let (model, optimizer, schedule, state) = match restored {
        Some(r) => {
            let schedule = match (r.scheduler, of_step) {
                (Some(s), _) => Schedule::Scheduler(s),
                (None, Some(f)) => Schedule::OfStep(f),
                (None, None) => {
                    let problem = CheckpointProblem::Damaged("the learning-rate schedule was not restored".into());
                    return Err(Error::Checkpoint { path: r.path, problem });
                }
            };
            (r.model, r.optimizer, schedule, r.state)
        }
        None => {
            let Some(of_step) = of_step else {
                return Err(Error::Checkpoint { path: store.dir().to_path_buf(), problem: CheckpointProblem::Missing });
            };
            let (model, optimizer, step) = task.restore_legacy(run, model, optimizer)?.ok_or_else(|| {
                Error::Checkpoint { path: store.dir().to_path_buf(), problem: CheckpointProblem::Missing }
            })?;
            (model, optimizer, Schedule::OfStep(of_step), fresh_state(step))
        }
    };
    task.resumed(run, &model, state.step, progress)?;
    Ok((model, optimizer, schedule, state))
}

fn save<T: TrainTask>(
    task: &mut T,
    run: &Path,
    store: &CheckpointStore,
    (model, optimizer, schedule): (&T::Model, &ModuleOptimizer, &Schedule),
    state: &LoopState,
) -> Result<()> {
    store.save(model, optimizer, schedule.scheduler(), state)?;
    task.checkpointed(run, model, state)
}

/// Running sums of the step figures between two `train` records.
struct Window<F> {
    steps: usize,
    sum: F,
    since: Option<Instant>,
}

impl<F: Default> Default for Window<F> {
    fn default() -> Self {
        Window { steps: 0, sum: F::default(), since: None }
    }
}

impl<F: StepFigures> Window<F> {
    fn add(&mut self, figures: &F) {
        self.since.get_or_insert_with(Instant::now);
        self.steps += 1;
        self.sum.accumulate(figures);
    }

    /// The means since the last record and the steps per second, or `None` after no finite step.
    fn take(&mut self) -> Option<(F, f64)> {
        if self.steps == 0 {
            return None;
        }
        let n = self.steps as f64;
        let elapsed = self.since.map_or(0.0, |t| t.elapsed().as_secs_f64());
        let mut mean = std::mem::take(&mut self.sum);
        mean.divide(n);
        *self = Window::default();
        Some((mean, if elapsed > 0.0 { n / elapsed } else { 0.0 }))
    }
}

#[cfg(test)]
#[path = "driver_tests.rs"]
mod tests;
