//! The machine's own limit beside the network cases: `cargo bench --bench peak`.
//!
//! Prints the peak f32 FMA rate per instruction set the CPU has (one core, then every core at
//! once: `deformnet_kernels::peak`), every network's FLOP count from its layer shapes
//! (`deformnet::model::NetworkFlops`), and for the reference network at full width on flex the
//! B16 training step, B16 forward and B1 inference timed as `benches/net.rs` times them
//! (`benches/ops/timing.rs`), with the GFLOP/s they achieve and the fraction of the all-core
//! peak of the instruction set the convolution kernels run on (`DEFORMNET_KERNELS=avx2` forces
//! the 8-lane kernels on an AVX-512 machine). `-- --no-timing` prints peaks and counts only.

// The shared timer; this bench takes no case filter, so the filter half of the file is unused here.
#[allow(dead_code)]
#[path = "ops/timing.rs"]
mod timing;

use burn::module::Module;
use burn::optim::GradientsParams;
use burn::tensor::{Device, Distribution, Tensor};
use deformnet::backend::{BackendKind, autodiff_device};
use deformnet::model::{DeformNetConfig, NetworkFlops, ReferenceNet, ReferenceNetConfig};
use deformnet::ops::ffd::FfdBasis;
use deformnet::train::deformnet::{DeformTrainConfig, TemplateChoice};
use deformnet_kernels::dispatch::{self, InstructionSet};
use deformnet_kernels::peak::{PeakFma, peak_fma};

/// Loop steps per thread and run: about 0.1 s per run at 70 GFLOP/s per core with AVX2.
const ITERATIONS: u64 = 40_000_000;
const REPEATS: usize = 5;
/// The reference network's inputs (refbench.py's `make_net_data`): 128 px RGB, 32^3 voxels.
const IMAGE: usize = 128;
const GRID: usize = 32;
const BATCH: usize = 16;
/// Template points per item: the training and forward cases', and inference's, as in benches/net.rs.
const POINTS: usize = 1024;
const INFERENCE_POINTS: usize = 16384;

/// `/proc/cpuinfo`'s first `cpu MHz` (the clock the OS reports, not necessarily the boost clock).
fn cpu_mhz() -> Option<f64> {
    let info = std::fs::read_to_string("/proc/cpuinfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("cpu MHz"))?;
    line.split(':').nth(1)?.trim().parse().ok()
}

fn print_peaks(cores: usize) -> Vec<PeakFma> {
    let mhz = cpu_mhz();
    let at = mhz.map_or(String::new(), |m| format!(" (at /proc/cpuinfo's {m:.0} MHz: flop per cycle per core)"));
    println!("peak f32 FMA{at}:");
    let mut all_cores = Vec::new();
    for isa in InstructionSet::on_this_cpu() {
        for threads in [1, cores] {
            let Some(peak) = peak_fma(isa, threads, ITERATIONS, REPEATS) else { continue };
            let per_cycle = mhz.map_or(String::new(), |m| format!("{:>8.1}", peak.gflops * 1e3 / m / threads as f64));
            println!("  {isa:<10} {threads:>3} thread(s) {:>10.1} GFLOP/s {per_cycle}", peak.gflops);
            if threads == cores {
                all_cores.push(peak);
            }
        }
    }
    all_cores
}

fn print_counts(device: &Device) -> deformnet::Result<NetworkFlops> {
    let reference = ReferenceNetConfig::new(1).init(device)?;
    println!("FLOP counts (GFLOP: forward / input grad / weight grad / training step):");
    let row = |name: &str, f: &NetworkFlops| {
        let g = |v: u64| v as f64 / 1e9;
        println!(
            "  {name:<32} {:>9.2} {:>9.2} {:>9.2} {:>9.2}",
            g(f.forward()),
            g(f.input_grad()),
            g(f.weight_grad()),
            g(f.training())
        );
    };
    for batch in [BATCH, 1] {
        row(&format!("reference net B{batch}"), &NetworkFlops::reference_net(&reference, IMAGE, GRID, batch));
    }
    for (name, config) in [("small", DeformNetConfig::small()), ("paper", DeformNetConfig::paper())] {
        let net = config.init(device)?;
        for batch in [BATCH, 1] {
            row(&format!("deformnet {name} B{batch}"), &NetworkFlops::deformnet(&net, &config, batch));
        }
    }
    Ok(NetworkFlops::reference_net(&reference, IMAGE, GRID, BATCH))
}

/// `batch` templates of `n` points spread through the centred unit cube.
fn templates(batch: usize, n: usize) -> Vec<Vec<[f32; 3]>> {
    let coordinate = |i: usize, axis: usize| ((i * [7919, 104729, 1299709][axis]) % 1000) as f32 / 1000.0 - 0.5;
    (0..batch).map(|b| (0..n).map(|i| [0, 1, 2].map(|a| coordinate(i + b * n, a))).collect()).collect()
}

fn inputs(batch: usize, device: &Device) -> (Tensor<4>, Tensor<5>) {
    let image = Tensor::<4>::random([batch, 3, IMAGE, IMAGE], Distribution::Normal(0.0, 1.0), device);
    let voxels = Tensor::<5>::random([batch, 1, GRID, GRID, GRID], Distribution::Bernoulli(0.3), device);
    (image, voxels)
}

/// Median ms of a forward without autodiff to the deformed points, as benches/net.rs times it.
fn forward_ms(name: &str, net: &ReferenceNet, batch: usize, points: usize, device: &Device) -> deformnet::Result<f64> {
    let clouds = templates(batch, points);
    let refs: Vec<&[[f32; 3]]> = clouds.iter().map(Vec::as_slice).collect();
    let basis = FfdBasis::from_templates(&refs, [3, 3, 3], device)?;
    let (image, voxels) = inputs(batch, device);
    let mut failed = None;
    let ms =
        timing::time_case(name, 1, 5, 30.0, || match basis.deform_grid(net.forward(image.clone(), voxels.clone())) {
            Ok(points) => drop(points.into_data()),
            Err(e) => failed = Some(e),
        });
    failed.map_or(Ok(ms), Err)
}

/// Median ms of a B16 training step (forward, the paper's training loss, backward, Adam), as
/// benches/net/step.rs times it.
fn train_step_ms(name: &str, net: ReferenceNet, device: &Device) -> deformnet::Result<f64> {
    let config = DeformTrainConfig::paper(DeformNetConfig::small(), TemplateChoice::RandomSameCategory, 1);
    let (loss, rate, mut optimizer) = (config.training_loss()?, config.learning_rate, config.optimizer());
    let clouds = templates(BATCH, POINTS);
    let refs: Vec<&[[f32; 3]]> = clouds.iter().map(Vec::as_slice).collect();
    let basis = FfdBasis::from_templates(&refs, [3, 3, 3], device)?;
    let target = Tensor::<3>::random([BATCH, POINTS, 3], Distribution::Uniform(-0.5, 0.5), device);
    let (image, voxels) = inputs(BATCH, device);
    let (mut model, mut failed) = (Some(net), None);
    let ms = timing::time_case(name, 1, 3, 60.0, || {
        let m = model.take().expect("the model is put back after every step");
        let offsets = m.forward(image.clone(), voxels.clone());
        let terms = basis.deform_grid(offsets.clone()).and_then(|p| loss.forward(p, offsets, target.clone(), None));
        model = Some(match terms {
            Ok(terms) => {
                let grads = GradientsParams::from_grads(terms.total.backward(), &m);
                let m = optimizer.step(rate, m, grads);
                // Wait for the update (an asynchronous device would defer it to the next step).
                if let Err(e) = device.sync() {
                    eprintln!("{name}: sync failed: {e:?}");
                }
                m
            }
            Err(e) => {
                failed = Some(e);
                m
            }
        });
    });
    failed.map_or(Ok(ms), Err)
}

fn print_rates(flops: &NetworkFlops, peaks: &[PeakFma]) -> deformnet::Result<()> {
    let device = autodiff_device(BackendKind::Flex, None)?;
    device.seed(0);
    let net = ReferenceNetConfig::new(1).init(&device)?;
    let plain = device.clone().inner();
    let valid = net.valid();
    let one = NetworkFlops::reference_net(&valid, IMAGE, GRID, 1);
    println!("{:<52} {:>10} {:>10} {:>10}", "case", "median ms", "min ms", "samples");
    let cases = [
        ("training step B16", flops.training(), train_step_ms("reference net B16 training step [flex]", net, &device)?),
        (
            "forward B16",
            flops.forward(),
            forward_ms("reference net B16 forward [flex]", &valid, BATCH, POINTS, &plain)?,
        ),
        (
            "inference B1",
            one.forward(),
            forward_ms("reference net B1 inference [flex]", &valid, 1, INFERENCE_POINTS, &plain)?,
        ),
    ];
    let kernels = dispatch::conv_kernels();
    let peak = peaks.iter().find(|p| Some(p.isa) == kernels);
    let against = peak.map_or("no peak measured".to_string(), |p| format!("{:.1} GFLOP/s {}", p.gflops, p.isa));
    println!("achieved, against the all-core peak of the kernels' instruction set ({against}):");
    for (name, count, ms) in cases {
        let gflops = count as f64 / (ms * 1e-3) / 1e9;
        let fraction = peak.map_or(String::new(), |p| format!("{:>7.1}% of peak", 100.0 * gflops / p.gflops));
        println!("  {name:<20} {:>9.2} GFLOP {ms:>9.1} ms {gflops:>8.1} GFLOP/s {fraction}", count as f64 / 1e9);
    }
    Ok(())
}

fn main() {
    if let Err(e) = dispatch::kernel_choice() {
        eprintln!("{e}");
        std::process::exit(2);
    }
    let allocator = timing::steady_state_allocator();
    let cores = std::thread::available_parallelism().map_or(1, usize::from);
    println!("allocator: {allocator}, {cores} cores, conv kernels: {:?}", dispatch::conv_kernels());
    let peaks = print_peaks(cores);
    let timed = !std::env::args().any(|a| a == "--no-timing");
    let result =
        print_counts(&Device::flex()).and_then(|flops| if timed { print_rates(&flops, &peaks) } else { Ok(()) });
    if let Err(e) = result {
        eprintln!("peak bench: {e}");
        std::process::exit(1);
    }
}
