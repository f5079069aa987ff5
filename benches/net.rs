//! Network benchmarks: `cargo bench --bench net [-- WORD...]` (the cases whose names contain
//! every WORD). Results and PyTorch's figures
//! beside them: benches/README.md (`benches/run.sh` measures both in one run).
//!
//! Networks: the reference network at full width (`ReferenceNetConfig::new(1)`, 3.68M
//! parameters, the PyTorch peer of `refbench.py net`) and DeformNet's `small` and `paper`
//! configs, on random inputs of their sizes. For each: a training step at batch 16 (forward,
//! Chamfer loss, backward, Adam), a forward at batch 16 without autodiff and inference at
//! batch 1, both ending in the deformed template points as PyTorch's `model(img, vox, tmpl)` does.
//!
//! Every case runs in a child process of its own (this binary with `--case NAME`), so the peak
//! resident memory it reports is its own. Cases on flex run by default, plus the `small` config
//! on ndarray and wgpu; `DEFORMNET_BENCH_SLOW=1` adds the large networks on ndarray and wgpu
//! (minutes per step: ndarray's and lavapipe's 3D convolutions). Where the time goes inside a
//! network: `benches/net_parts.rs`.

#[path = "net/step.rs"]
mod step;
#[path = "ops/timing.rs"]
mod timing;

use burn::module::Module;
use burn::tensor::{Device, Distribution, Tensor};
use deformnet::backend::{BackendKind, autodiff_device};
use deformnet::model::{DeformNetConfig, ReferenceNetConfig};
use deformnet::ops::ffd::FfdBasis;
use rand::{Rng, SeedableRng};
use step::{StepInputs, time_training_step};

#[derive(Debug, Clone, Copy, PartialEq)]
enum Net {
    Reference,
    Small,
    Paper,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Work {
    TrainStep,
    Forward,
    Inference,
}

/// Template points per item at training time and for the forward cases.
const POINTS: usize = 1024;
const BATCH: usize = 16;

struct Case {
    net: Net,
    work: Work,
    backend: BackendKind,
}

impl Case {
    fn all() -> Vec<Case> {
        let slow = std::env::var_os("DEFORMNET_BENCH_SLOW").is_some();
        let mut cases = Vec::new();
        for backend in [BackendKind::Flex, BackendKind::NdArray, BackendKind::Wgpu] {
            for net in [Net::Reference, Net::Small, Net::Paper] {
                if backend != BackendKind::Flex && net != Net::Small && !slow {
                    continue;
                }
                for work in [Work::TrainStep, Work::Forward, Work::Inference] {
                    cases.push(Case { net, work, backend });
                }
            }
        }
        cases
    }

    fn name(&self) -> String {
        let net = match self.net {
            Net::Reference => "reference net (full width)",
            Net::Small => "deformnet small",
            Net::Paper => "deformnet paper",
        };
        let work = match self.work {
            Work::TrainStep => "B16 training step",
            Work::Forward => "B16 forward, no autodiff",
            Work::Inference => "B1 inference",
        };
        format!("{net} {work} [{}]", self.backend)
    }

    /// (image side, image channels, voxel grid side).
    fn sizes(&self) -> (usize, usize, usize) {
        match self.net {
            // refbench.py's `make_net_data`: 128 px RGB, 32^3 voxels.
            Net::Reference => (128, 3, 32),
            Net::Small => (DeformNetConfig::small().image_size(), 3, DeformNetConfig::small().grid_size),
            Net::Paper => (DeformNetConfig::paper().image_size(), 3, DeformNetConfig::paper().grid_size),
        }
    }

    fn run(&self) -> deformnet::Result<()> {
        let device = autodiff_device(self.backend, None)?;
        device.seed(0);
        let name = self.name();
        let (samples, budget) = match (self.backend, self.work) {
            (BackendKind::Flex, Work::Inference) => (20, 10.0),
            (BackendKind::Flex, _) => (7, 60.0),
            _ => (3, 60.0),
        };
        match self.net {
            Net::Reference => {
                let net = ReferenceNetConfig::new(1).init(&device)?;
                self.time(&name, net, |m, i, v| m.forward(i, v), &device, (samples, budget))
            }
            Net::Small | Net::Paper => {
                let config = if self.net == Net::Small { DeformNetConfig::small() } else { DeformNetConfig::paper() };
                let net = config.init(&device)?;
                self.time(&name, net, |m, i, v| m.forward(i, v), &device, (samples, budget))
            }
        }
    }

    /// Times this case's work on `net`; `forward` maps (images, voxels) to lattice offsets.
    fn time<M: Module>(
        &self,
        name: &str,
        net: M,
        forward: impl Fn(&M, Tensor<4>, Tensor<5>) -> Tensor<5>,
        device: &Device,
        (samples, budget): (usize, f64),
    ) -> deformnet::Result<()> {
        let (side, channels, grid) = self.sizes();
        let batch = if self.work == Work::Inference { 1 } else { BATCH };
        let points = if self.work == Work::Inference { 16384 } else { POINTS };
        let inputs = |device: &Device| {
            let image = Tensor::<4>::random([batch, channels, side, side], Distribution::Normal(0.0, 1.0), device);
            let voxels = Tensor::<5>::random([batch, 1, grid, grid, grid], Distribution::Bernoulli(0.3), device);
            (image, voxels)
        };
        let templates = clouds(batch, points, 1);
        let refs: Vec<&[[f32; 3]]> = templates.iter().map(Vec::as_slice).collect();
        if self.work == Work::TrainStep {
            let basis = FfdBasis::from_templates(&refs, [3, 3, 3], device)?;
            let target = Tensor::<3>::random([batch, points, 3], Distribution::Uniform(-0.5, 0.5), device);
            let (image, voxels) = inputs(device);
            let step = StepInputs { image, voxels, basis: &basis, target };
            return time_training_step(name, net, forward, &step, device, (1, samples, budget));
        }
        let plain_device = device.clone().inner();
        let plain = net.valid();
        let basis = FfdBasis::from_templates(&refs, [3, 3, 3], &plain_device)?;
        let (image, voxels) = inputs(&plain_device);
        let warmup = if self.work == Work::Inference { 3 } else { 1 };
        let mut failed = None;
        timing::time_case(name, warmup, samples, budget, || {
            match basis.deform_grid(forward(&plain, image.clone(), voxels.clone())) {
                Ok(points) => drop(points.into_data()),
                Err(e) => failed = Some(e),
            }
        });
        failed.map_or(Ok(()), Err)
    }
}

/// `batch` clouds of `n` points uniform in the centred unit cube.
fn clouds(batch: usize, n: usize, seed: u64) -> Vec<Vec<[f32; 3]>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..batch).map(|_| (0..n).map(|_| [0, 1, 2].map(|_| rng.random_range(-0.5f32..0.5))).collect()).collect()
}

fn main() {
    let allocator = timing::steady_state_allocator();
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let Some(i) = args.iter().position(|a| a == "--case") {
        let name = args.get(i + 1).cloned().unwrap_or_default();
        let Some(case) = Case::all().into_iter().find(|c| c.name() == name) else {
            eprintln!("no case named {name:?}");
            std::process::exit(2);
        };
        if let Err(e) = case.run() {
            println!("{name}: skipped: {e}");
        }
        return;
    }
    let filter = timing::Filter::from_args();
    println!("allocator: {allocator}, {} threads", deformnet::backend::cpu_threads());
    timing::print_header();
    let exe = std::env::current_exe().expect("the bench binary's path");
    for case in Case::all() {
        let name = case.name();
        if !filter.matches(&name) {
            continue;
        }
        match std::process::Command::new(&exe).args(["--case", &name]).env("DEFORMNET_BENCH_OWN_PROCESS", "1").status()
        {
            Ok(s) if s.success() => {}
            Ok(s) => println!("{name}: failed ({s})"),
            Err(e) => println!("{name}: cannot start: {e}"),
        }
    }
}
