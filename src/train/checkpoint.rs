//! Checkpoints of a training run: model, optimizer, learning-rate schedule and loop state.
//!
//! A checkpoint is a folder `RUN/checkpoints/step-NNNNNNNN/` holding `model.bpk` (burnpack),
//! `optimizer.bpk`, `scheduler.bpk` (for loops whose rate comes from a burn scheduler) and
//! `state.json`. It is written into a hidden folder and
//! renamed into place, so a crash never leaves a half-written checkpoint under a real name;
//! `state.json` is written last and read first, so a folder without it is never trusted.
//!
//! Exact resume needs everything that influences the next step: the weights with their
//! `ParamId`s (burnpack keeps them, and the optimizer's moments are keyed by them), the
//! optimizer and scheduler state, the step, the random generator and the data position.

use std::path::{Path, PathBuf};

use burn::lr_scheduler::LrSchedulerRecord;
use burn::lr_scheduler::module_lr_scheduler::ModuleLrScheduler;
use burn::module::Module;
use burn::optim::ModuleOptimizer;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::progress::Progress;
use crate::{CheckpointProblem, Error, Result};

/// The folder of checkpoints inside a run folder.
pub const CHECKPOINT_DIR: &str = "checkpoints";
const MODEL_FILE: &str = "model.bpk";
const OPTIMIZER_FILE: &str = "optimizer.bpk";
const SCHEDULER_FILE: &str = "scheduler.bpk";
const STATE_FILE: &str = "state.json";
const PREFIX: &str = "step-";
/// The hidden folder a checkpoint is written into before it is renamed to `step-N`.
pub const PARTIAL_PREFIX: &str = ".partial-";

/// Where a ChaCha8 generator stands: with it, the stream continues exactly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct RngState {
    /// The generator's 32-byte seed.
    pub seed: [u8; 32],
    /// The generator's stream.
    pub stream: u64,
    /// The word position within the stream.
    pub word_pos: u128,
}

impl RngState {
    /// The state of `rng`.
    pub fn capture(rng: &ChaCha8Rng) -> Self {
        RngState { seed: rng.get_seed(), stream: rng.get_stream(), word_pos: rng.get_word_pos() }
    }

    /// A generator at this state.
    pub fn restore(&self) -> ChaCha8Rng {
        use rand::SeedableRng;
        let mut rng = ChaCha8Rng::from_seed(self.seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(self.word_pos);
        rng
    }
}

/// The best validation figure so far and the step that reached it (lower is better).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BestMetric {
    /// The step of the best validation.
    pub step: u64,
    /// Its validation figure.
    pub value: f64,
}

/// The training loop's own state, saved beside the weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoopState {
    /// Optimizer steps taken.
    pub step: u64,
    /// The loop's random generator (template draws, augmentation).
    pub rng: RngState,
    /// Items consumed from the data stream, so that a resumed run reads the same next batch.
    pub data_position: u64,
    /// The best validation figure, whose checkpoint is never pruned.
    pub best: Option<BestMetric>,
}

/// A run's checkpoints: saving, pruning and finding them again.
#[derive(Debug, Clone)]
pub struct CheckpointStore {
    dir: PathBuf,
    keep_last: usize,
}

/// What [`CheckpointStore::load`] gives back.
pub struct Restored<M> {
    /// The model, with the checkpoint's weights.
    pub model: M,
    /// The optimizer, with the checkpoint's state.
    pub optimizer: ModuleOptimizer,
    /// Restored when one was given to load into.
    pub scheduler: Option<ModuleLrScheduler>,
    /// The loop state of the checkpoint.
    pub state: LoopState,
    /// The checkpoint's folder.
    pub path: PathBuf,
}

impl CheckpointStore {
    /// The checkpoints of the run in `run_dir`, keeping the newest `keep_last` (at least 1) and the best.
    pub fn new(run_dir: impl AsRef<Path>, keep_last: usize) -> Result<Self> {
        if keep_last == 0 {
            return Err(Error::InvalidArgument("keep_last must be at least 1 checkpoint".into()));
        }
        Ok(CheckpointStore { dir: run_dir.as_ref().join(CHECKPOINT_DIR), keep_last })
    }

    /// The checkpoints' folder (`RUN/checkpoints`).
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The folder of the checkpoint at `step`.
    pub fn path_of(&self, step: u64) -> PathBuf {
        self.dir.join(format!("{PREFIX}{step:08}"))
    }

    /// Writes a checkpoint for `state.step`, replacing one of the same step, then prunes all but
    /// the newest `keep_last` and the best. `scheduler`: `None` for a loop that computes its
    /// rate from the step itself.
    pub fn save<M: Module>(
        &self,
        model: &M,
        optimizer: &ModuleOptimizer,
        scheduler: Option<&ModuleLrScheduler>,
        state: &LoopState,
    ) -> Result<PathBuf> {
        std::fs::create_dir_all(&self.dir).map_err(|e| Error::io(&self.dir, e))?;
        self.remove_partials()?;
        let partial = tempfile::Builder::new()
            .prefix(PARTIAL_PREFIX)
            .tempdir_in(&self.dir)
            .map_err(|e| Error::io(&self.dir, e))?;
        let p = partial.path();
        let record_error = |file: &str, e: burn::store::RecordError| Error::format(p.join(file), e.to_string());
        // `valid()` first: burn keeps batch-norm running statistics per thread while training and
        // merges them only there, so a record of the training module would store stale ones.
        model.valid().save_file(p.join(MODEL_FILE)).map_err(|e| record_error(MODEL_FILE, e))?;
        optimizer.save(p.join(OPTIMIZER_FILE)).map_err(|e| record_error(OPTIMIZER_FILE, e))?;
        if let Some(scheduler) = scheduler {
            scheduler.to_record().save(p.join(SCHEDULER_FILE)).map_err(|e| record_error(SCHEDULER_FILE, e))?;
        }
        crate::io::write_json(p.join(STATE_FILE), state, "the loop state")?;

        let target = self.path_of(state.step);
        if target.exists() {
            std::fs::remove_dir_all(&target).map_err(|e| Error::io(&target, e))?;
        }
        let partial = partial.keep();
        std::fs::rename(&partial, &target).map_err(|e| Error::io(&target, e))?;
        self.prune(state.best.map(|b| b.step))?;
        Ok(target)
    }

    /// Steps of the complete checkpoints (those with a `state.json`), oldest first.
    pub fn steps(&self) -> Result<Vec<u64>> {
        let entries = match std::fs::read_dir(&self.dir) {
            Ok(e) => e,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
            Err(e) => return Err(Error::io(&self.dir, e)),
        };
        let mut steps: Vec<u64> = entries
            .flatten()
            .filter_map(|e| e.file_name().to_str()?.strip_prefix(PREFIX)?.parse().ok())
            .filter(|&s| self.path_of(s).join(STATE_FILE).is_file())
            .collect();
        steps.sort_unstable();
        Ok(steps)
    }

    /// Loads the checkpoint at `step` into freshly initialised `model`, `optimizer` and, when
    /// given, `scheduler` (built from the run's own config: a checkpoint of another architecture
    /// fails to load).
    pub fn load<M: Module>(
        &self,
        step: u64,
        model: M,
        optimizer: ModuleOptimizer,
        scheduler: Option<ModuleLrScheduler>,
    ) -> Result<Restored<M>> {
        let path = self.path_of(step);
        let state_path = path.join(STATE_FILE);
        let state = self.read_state(step)?;
        if state.step != step {
            return Err(Error::format(
                &state_path,
                format!("says step {} but lies in the folder of step {step}", state.step),
            ));
        }
        let file = |name: &str| path.join(name);
        let model = model
            .try_load_file(file(MODEL_FILE))
            .map_err(|e| Error::format(file(MODEL_FILE), format!("cannot load the weights: {e}")))?;
        let optimizer = optimizer
            .load(file(OPTIMIZER_FILE))
            .map_err(|e| Error::format(file(OPTIMIZER_FILE), format!("cannot load the optimizer state: {e}")))?;
        let scheduler = scheduler
            .map(|s| {
                let record = LrSchedulerRecord::load(file(SCHEDULER_FILE))
                    .map_err(|e| Error::format(file(SCHEDULER_FILE), format!("cannot load the schedule: {e}")))?;
                Ok::<_, Error>(s.load_record(record))
            })
            .transpose()?;
        Ok(Restored { model, optimizer, scheduler, state, path })
    }

    /// Only the weights of the checkpoint at `step`, into `model` (for evaluation and export).
    pub fn load_model<M: Module>(&self, step: u64, model: M) -> Result<M> {
        let file = self.path_of(step).join(MODEL_FILE);
        if !self.path_of(step).join(STATE_FILE).is_file() {
            let problem = CheckpointProblem::Damaged("not a complete checkpoint (no state.json)".into());
            return Err(Error::Checkpoint { path: self.path_of(step), problem });
        }
        model.try_load_file(&file).map_err(|e| Error::format(&file, format!("cannot load the weights: {e}")))
    }

    /// The best step recorded by the newest complete checkpoint, if its checkpoint still exists.
    pub fn best_step(&self) -> Result<Option<u64>> {
        let steps = self.steps()?;
        let Some(&newest) = steps.last() else { return Ok(None) };
        let state = self.read_state(newest)?;
        Ok(state.best.map(|b| b.step).filter(|s| steps.contains(s)))
    }

    /// The `state.json` of the checkpoint at `step`.
    fn read_state(&self, step: u64) -> Result<LoopState> {
        crate::io::read_json(self.path_of(step).join(STATE_FILE), "a checkpoint state")
    }

    /// The newest checkpoint that loads. A damaged one (truncated file, foreign architecture) is
    /// reported through `progress.warn` and the one before it is tried. `Ok(None)` when there is none;
    /// an error only when checkpoints exist and none of them loads.
    pub fn load_latest<M: Module>(
        &self,
        model: M,
        optimizer: ModuleOptimizer,
        scheduler: Option<ModuleLrScheduler>,
        progress: &dyn Progress,
    ) -> Result<Option<Restored<M>>> {
        let steps = self.steps()?;
        let mut last_error = None;
        for &step in steps.iter().rev() {
            match self.load(step, model.clone(), optimizer.clone(), scheduler.clone()) {
                Ok(r) => return Ok(Some(r)),
                Err(e) => {
                    progress.warn(&format!("checkpoint at step {step} is unusable, trying the one before: {e}"));
                    last_error = Some(e);
                }
            }
        }
        match last_error {
            None => Ok(None),
            Some(e) => Err(e),
        }
    }

    /// Removes the hidden folders of writes that a killed process never renamed into place (one
    /// process writes a run's checkpoints, so any found before a write are stale).
    fn remove_partials(&self) -> Result<()> {
        let entries = std::fs::read_dir(&self.dir).map_err(|e| Error::io(&self.dir, e))?;
        for entry in entries.flatten() {
            if entry.file_name().to_str().is_some_and(|n| n.starts_with(PARTIAL_PREFIX)) {
                let p = entry.path();
                std::fs::remove_dir_all(&p).map_err(|e| Error::io(&p, e))?;
            }
        }
        Ok(())
    }

    fn prune(&self, best: Option<u64>) -> Result<()> {
        let steps = self.steps()?;
        let keep_from = steps.len().saturating_sub(self.keep_last);
        for &s in &steps[..keep_from] {
            if Some(s) != best {
                let p = self.path_of(s);
                std::fs::remove_dir_all(&p).map_err(|e| Error::io(&p, e))?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
#[path = "checkpoint_tests.rs"]
mod tests;
