use burn::lr_scheduler::step::StepLrSchedulerConfig;
use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Tensor, TensorData};
use rand::{Rng, SeedableRng};

use super::*;
use crate::ops::host::read_vec;

#[derive(Module, Debug)]
struct Tiny {
    fc: Linear,
}

fn tiny(inputs: usize, seed: u64, device: &Device) -> Tiny {
    crate::backend::init_seeded(device, seed, || Tiny { fc: LinearConfig::new(inputs, 1).init(device) })
}

fn fresh_optimizer() -> ModuleOptimizer {
    AdamConfig::new().with_beta_1(0.95).with_epsilon(1e-8).init()
}

fn fresh_scheduler() -> ModuleLrScheduler {
    // The rate drops at steps 4 and 8: a resume at step 6 must land between the two.
    StepLrSchedulerConfig::new(0.05, 4).init().unwrap()
}

/// One step on a batch drawn from `rng`: resuming must restore the generator, not only the weights.
fn train_step(
    model: Tiny,
    optimizer: &mut ModuleOptimizer,
    scheduler: &mut ModuleLrScheduler,
    rng: &mut ChaCha8Rng,
    device: &Device,
) -> Tiny {
    let x: Vec<f32> = (0..8 * 3).map(|_| rng.random_range(-1.0..1.0)).collect();
    let y: Vec<f32> = x.chunks(3).map(|p| p[0] - 2.0 * p[1] + 0.5 * p[2] + 0.3).collect();
    let x = Tensor::<2>::from_data(TensorData::new(x, [8, 3]), device);
    let y = Tensor::<2>::from_data(TensorData::new(y, [8, 1]), device);
    let err = model.fc.forward(x) - y;
    let loss = (err.clone() * err).mean();
    let grads = GradientsParams::from_grads(loss.backward(), &model);
    optimizer.step(scheduler.step(), model, grads)
}

fn weights(model: &Tiny) -> Vec<f32> {
    let mut w: Vec<f32> = read_vec("test", model.fc.weight.val()).unwrap();
    w.extend(read_vec::<f32, 1, _>("test", model.fc.bias.as_ref().unwrap().val()).unwrap());
    w
}

fn state(step: u64, rng: &ChaCha8Rng, best: Option<BestMetric>) -> LoopState {
    LoopState { step, rng: RngState::capture(rng), data_position: step * 8, best }
}

#[test]
fn resume_continues_exactly() {
    let device = Device::flex().autodiff();
    let run = tempfile::tempdir().unwrap();
    let store = CheckpointStore::new(run.path(), 3).unwrap();

    // One run of 12 steps, checkpointed after step 6.
    let (mut model, mut optimizer, mut scheduler) = (tiny(3, 1, &device), fresh_optimizer(), fresh_scheduler());
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for step in 1..=12 {
        model = train_step(model, &mut optimizer, &mut scheduler, &mut rng, &device);
        if step == 6 {
            store.save(&model, &optimizer, Some(&scheduler), &state(6, &rng, None)).unwrap();
        }
    }
    let straight = weights(&model);

    // A new "process": other initial weights, fresh optimizer and schedule, then the checkpoint.
    let restored = store
        .load_latest(tiny(3, 77, &device), fresh_optimizer(), Some(fresh_scheduler()), &crate::progress::NoProgress)
        .unwrap()
        .expect("a checkpoint");
    assert_eq!(restored.state.step, 6);
    assert_eq!(restored.state.data_position, 48);
    let (mut model, mut optimizer, mut scheduler) = (restored.model, restored.optimizer, restored.scheduler.unwrap());
    let mut rng = restored.state.rng.restore();
    for _ in 7..=12 {
        model = train_step(model, &mut optimizer, &mut scheduler, &mut rng, &device);
    }
    assert_eq!(weights(&model), straight, "resumed weights differ from the straight run");

    // Without the optimizer state the same six steps end elsewhere: the test can tell.
    let restored = store.load(6, tiny(3, 77, &device), fresh_optimizer(), Some(fresh_scheduler())).unwrap();
    let (mut model, mut scheduler) = (restored.model, restored.scheduler.unwrap());
    let (mut optimizer, mut rng) = (fresh_optimizer(), restored.state.rng.restore());
    for _ in 7..=12 {
        model = train_step(model, &mut optimizer, &mut scheduler, &mut rng, &device);
    }
    assert_ne!(weights(&model), straight);
}

#[test]
fn damaged_newest_checkpoint_falls_back_to_the_previous() {
    struct Warnings(std::sync::Mutex<Vec<String>>);
    impl Progress for Warnings {
        fn warn(&self, m: &str) {
            self.0.lock().unwrap().push(m.to_string());
        }
    }
    let device = Device::flex().autodiff();
    let run = tempfile::tempdir().unwrap();
    let store = CheckpointStore::new(run.path(), 3).unwrap();
    let (mut model, mut optimizer, mut scheduler) = (tiny(3, 1, &device), fresh_optimizer(), fresh_scheduler());
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for step in 1..=4 {
        model = train_step(model, &mut optimizer, &mut scheduler, &mut rng, &device);
        if step % 2 == 0 {
            store.save(&model, &optimizer, Some(&scheduler), &state(step, &rng, None)).unwrap();
        }
    }
    let newest = store.path_of(4).join(MODEL_FILE);
    let bytes = std::fs::read(&newest).unwrap();
    std::fs::write(&newest, &bytes[..bytes.len() / 2]).unwrap();

    let warnings = Warnings(Default::default());
    let r =
        store.load_latest(tiny(3, 5, &device), fresh_optimizer(), Some(fresh_scheduler()), &warnings).unwrap().unwrap();
    assert_eq!(r.state.step, 2);
    let w = warnings.0.lock().unwrap();
    assert_eq!(w.len(), 1);
    assert!(w[0].contains("step 4") && w[0].contains("model.bpk"), "{w:?}");
    drop(w);

    // A model of another shape does not load either, and the error names the file.
    let e = store.load(2, tiny(4, 5, &device), fresh_optimizer(), Some(fresh_scheduler())).err().expect("an error");
    assert!(e.to_string().contains("model.bpk"), "{e}");

    // When nothing loads, the error says why.
    std::fs::write(store.path_of(2).join(MODEL_FILE), b"garbage").unwrap();
    let e = store.load_latest(tiny(3, 5, &device), fresh_optimizer(), Some(fresh_scheduler()), &warnings).err();
    assert!(e.expect("an error").to_string().contains("model.bpk"));
}

#[test]
fn pruning_keeps_the_newest_and_the_best() {
    let device = Device::flex().autodiff();
    let run = tempfile::tempdir().unwrap();
    let store = CheckpointStore::new(run.path(), 2).unwrap();
    let (model, optimizer, scheduler) = (tiny(3, 1, &device), fresh_optimizer(), fresh_scheduler());
    let rng = ChaCha8Rng::seed_from_u64(0);
    let best = Some(BestMetric { step: 1, value: 0.25 });
    for step in 1..=5 {
        store.save(&model, &optimizer, Some(&scheduler), &state(step, &rng, best)).unwrap();
    }
    assert_eq!(store.steps().unwrap(), [1, 4, 5]);
    // Re-saving a step replaces it; no partial folder is left behind.
    store.save(&model, &optimizer, Some(&scheduler), &state(5, &rng, best)).unwrap();
    let names: Vec<String> = std::fs::read_dir(store.dir())
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 3, "{names:?}");
    assert!(CheckpointStore::new(run.path(), 0).is_err());
}
