use std::path::Path;

use burn::nn::{Linear, LinearConfig};
use burn::optim::SgdConfig;
use burn::prelude::*;
use serde::Serialize;
use serde_json::Value;

use super::*;
use crate::progress::NoProgress;
use crate::train::retrieval::RetrievalFigures;

/// A one-weight model `y = w x`, trained by plain SGD on `(w - target)^2`: every step's loss,
/// gradient and update are known in closed form, so the driver's bookkeeping can be checked
/// against numbers worked out here, not by the driver.
struct Toy {
    config: ToyConfig,
    device: Device,
    /// Steps whose loss is made NaN.
    poisoned: Vec<u64>,
    /// The loss of every step the task computed, in order.
    losses: Vec<f64>,
    checkpointed: Vec<u64>,
}

#[derive(Debug, Clone, Serialize)]
struct ToyConfig {
    target: f64,
    rate: f64,
    steps: u64,
    max_bad_steps: usize,
}

#[derive(Debug, Clone, Copy, Serialize)]
struct Distance {
    distance: f64,
}

impl ValidationFigures for Distance {
    fn figure(&self) -> f64 {
        self.distance
    }
    fn status(&self) -> String {
        format!("distance {}", self.distance)
    }
}

fn weight(model: &Linear) -> f64 {
    model.weight.val().try_into_vec_as::<f32>().unwrap()[0] as f64
}

impl TrainTask for Toy {
    type Model = Linear;
    type Config = ToyConfig;
    type Figures = RetrievalFigures;
    type Validation = Distance;
    const RESUME_MAY_CHANGE: &'static [&'static str] = &["steps"];

    fn config(&self) -> &ToyConfig {
        &self.config
    }
    fn policy(&self) -> RunPolicy {
        RunPolicy {
            seed: 7,
            log_every: 3,
            validate_every: 4,
            checkpoint_every: 0,
            keep_last: 1,
            max_bad_steps: self.config.max_bad_steps,
        }
    }
    fn device(&self) -> &Device {
        &self.device
    }
    fn init_model(&self, device: &Device) -> Result<Linear> {
        let model = LinearConfig::new(1, 1).with_bias(false).init(device);
        // A fixed start, so that runs do not depend on the seeded generator.
        let w = Tensor::<2>::from_data(TensorData::new(vec![0.0f32], [1, 1]), device);
        Ok(Linear { weight: burn::module::Param::from_tensor(w), ..model })
    }
    fn optimizer(&self) -> ModuleOptimizer {
        SgdConfig::new().init()
    }
    fn schedule(&self) -> Result<Schedule> {
        let rate = self.config.rate;
        Ok(Schedule::OfStep(Box::new(move |_| rate)))
    }
    fn step(&mut self, model: &Linear, step: u64, _: &dyn Progress) -> Result<StepOutcome<RetrievalFigures>> {
        let one = Tensor::<2>::ones([1, 1], &self.device);
        let diff = model.forward(one).sub_scalar(self.config.target);
        let mut loss = diff.clone().mul(diff).sum();
        if self.poisoned.contains(&step) {
            loss = loss.mul_scalar(f32::NAN);
        }
        let value = loss.clone().into_scalar::<f32>() as f64;
        self.losses.push(value);
        let grads = GradientsParams::from_grads(loss.backward(), model);
        Ok(StepOutcome { grads: vec![(grads, self.device.clone())], figures: RetrievalFigures { loss: value } })
    }
    fn validate(&mut self, model: &Linear, _: u64) -> Result<Option<Distance>> {
        Ok(Some(Distance { distance: (weight(model) - self.config.target).abs() }))
    }
    fn checkpointed(&mut self, _: &Path, _: &Linear, state: &LoopState) -> Result<()> {
        self.checkpointed.push(state.step);
        Ok(())
    }
}

fn toy(steps: u64) -> Toy {
    let config = ToyConfig { target: 3.0, rate: 0.1, steps, max_bad_steps: 2 };
    Toy {
        config,
        device: Device::flex().autodiff(),
        poisoned: Vec::new(),
        losses: Vec::new(),
        checkpointed: Vec::new(),
    }
}

fn records(run: &Path, kind: &str) -> Vec<Value> {
    let text = std::fs::read_to_string(run.join("metrics.jsonl")).unwrap();
    text.lines().map(|l| serde_json::from_str::<Value>(l).unwrap()).filter(|r| r["kind"] == kind).collect()
}

fn checkpointed_weight(run: &Path, step: u64, task: &Toy) -> f64 {
    let store = CheckpointStore::new(run, 1).unwrap();
    weight(&store.load_model(step, task.init_model(&task.device).unwrap()).unwrap())
}

/// SGD on (w - 3)^2 from w = 0 at rate 0.1: w_{s+1} = w_s + 0.2 (3 - w_s), so w_s = 3 (1 - 0.8^s).
fn closed_form_weight(steps: i32) -> f64 {
    3.0 * (1.0 - 0.8f64.powi(steps))
}

#[test]
fn the_loop_steps_logs_validates_and_checkpoints_on_its_schedule() {
    let dir = tempfile::tempdir().unwrap();
    let mut task = toy(8);
    let report = drive(&mut task, 8, dir.path(), Session::to_end(Start::Fresh), &NoProgress).unwrap();
    assert_eq!((report.step, report.skipped_steps), (8, 0));
    assert!((checkpointed_weight(dir.path(), 8, &task) - closed_form_weight(8)).abs() < 1e-5);
    // Losses (w_s - 3)^2 = 9 * 0.64^s; train records every 3 steps and at the end, each the mean
    // of the steps since the last one.
    let expected =
        |steps: std::ops::Range<i32>| steps.clone().map(|s| 9.0 * 0.64f64.powi(s)).sum::<f64>() / steps.len() as f64;
    let train = records(dir.path(), "train");
    let steps: Vec<u64> = train.iter().map(|r| r["step"].as_u64().unwrap()).collect();
    assert_eq!(steps, [3, 6, 8]);
    for (r, range) in train.iter().zip([0..3, 3..6, 6..8]) {
        assert!((r["loss"].as_f64().unwrap() - expected(range.clone())).abs() < 1e-4, "{r} {range:?}");
        assert_eq!(r["learning_rate"].as_f64(), Some(0.1));
    }
    // Validation at step 4 and at the end; each validated step has a checkpoint, the best is the last.
    let validation: Vec<u64> = records(dir.path(), "validation").iter().map(|r| r["step"].as_u64().unwrap()).collect();
    assert_eq!(validation, [4, 8]);
    assert_eq!(task.checkpointed, [4, 8]);
    assert_eq!(report.best.map(|b| b.step), Some(8));
    let d = report.last_validation.unwrap().distance;
    assert!((d - (3.0 - closed_form_weight(8))).abs() < 1e-5, "{d}");
}

#[test]
fn non_finite_steps_are_skipped_and_too_many_in_a_row_stop_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let mut task = toy(8);
    task.poisoned = vec![1];
    let report = drive(&mut task, 8, dir.path(), Session::to_end(Start::Fresh), &NoProgress).unwrap();
    assert_eq!(report.skipped_steps, 1);
    // Step 1 made no update: 7 updates in all.
    assert!((checkpointed_weight(dir.path(), 8, &task) - closed_form_weight(7)).abs() < 1e-5);

    let dir = tempfile::tempdir().unwrap();
    let mut task = toy(8);
    task.poisoned = vec![5, 6];
    let e = drive(&mut task, 8, dir.path(), Session::to_end(Start::Fresh), &NoProgress).unwrap_err();
    assert!(matches!(e, Error::Diverged { step: 7, bad_steps: 2, .. }), "{e}");
    // The step-4 checkpoint of the validation is kept, and the run resumes from it.
    assert_eq!(CheckpointStore::new(dir.path(), 1).unwrap().steps().unwrap(), [4]);
    let mut task = toy(8);
    let report = drive(&mut task, 8, dir.path(), Session::to_end(Start::Resume), &NoProgress).unwrap();
    assert_eq!(report.step, 8);
    assert_eq!(task.losses.len(), 4, "steps 4 to 7 only");
}

#[test]
fn a_run_stopped_and_resumed_ends_where_the_straight_run_ends() {
    let straight = tempfile::tempdir().unwrap();
    let mut task = toy(8);
    drive(&mut task, 8, straight.path(), Session::to_end(Start::Fresh), &NoProgress).unwrap();
    let stopped = tempfile::tempdir().unwrap();
    let session = Session { start: Start::Fresh, max_steps: Some(3), max_seconds: None };
    let mut task = toy(8);
    assert_eq!(drive(&mut task, 8, stopped.path(), session, &NoProgress).unwrap().step, 3);
    let again = drive(&mut toy(8), 8, stopped.path(), Session::to_end(Start::Fresh), &NoProgress).unwrap_err();
    assert!(matches!(&again, Error::AlreadyExists { .. }), "{again}");
    // The step count may change on resume (RESUME_MAY_CHANGE), the target may not.
    let mut task = toy(9);
    assert_eq!(drive(&mut task, 8, stopped.path(), Session::to_end(Start::Resume), &NoProgress).unwrap().step, 8);
    let recorded: Value = crate::io::read_json(stopped.path().join("config.json"), "a config").unwrap();
    assert_eq!(recorded["steps"], 9, "config.json follows the allowed change");
    let (a, b) = (checkpointed_weight(straight.path(), 8, &task), checkpointed_weight(stopped.path(), 8, &task));
    assert_eq!(a, b);
    let mut other = toy(8);
    other.config.target = 2.0;
    let e = drive(&mut other, 8, stopped.path(), Session::to_end(Start::Resume), &NoProgress).unwrap_err();
    match e {
        Error::Checkpoint { problem: crate::CheckpointProblem::Foreign(fields), .. } => {
            assert_eq!(fields, "target: 3.0 vs 2.0")
        }
        other => panic!("expected a foreign-config error, got {other}"),
    }
}
