//! Times DeformNet's `small` config on flex (issue targets: a training step at batch 16 within
//! 300 ms, inference image -> offsets -> 16384 deformed points within 25 ms at batch 1):
//! `cargo run --example deformnet_timing [-- paper]`. Random inputs of the config's sizes; under the
//! dev profile the dependencies (burn) are at opt-level 3, this crate at 1.

#[path = "../benches/ops/timing.rs"]
mod timing;

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Distribution, Tensor};
use deformnet::model::{DeformNetConfig, chamfer_deformation_loss};
use deformnet::ops::ffd::FfdBasis;
use rand::{Rng, SeedableRng};

fn clouds(batch: usize, n: usize, seed: u64) -> Vec<Vec<[f32; 3]>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..batch).map(|_| (0..n).map(|_| [0, 1, 2].map(|_| rng.random_range(-0.5f32..0.5))).collect()).collect()
}

fn main() -> deformnet::Result<()> {
    let allocator = timing::steady_state_allocator();
    let paper = std::env::args().any(|a| a == "paper");
    let (name, config) = if paper { ("paper", DeformNetConfig::paper()) } else { ("small", DeformNetConfig::small()) };
    println!("DeformNet {name}, flex, {} threads, {allocator}", deformnet::backend::cpu_threads());
    println!("{:<52} {:>10} {:>10} {:>10}", "case", "median ms", "min ms", "samples");
    let device = Device::flex().autodiff();
    device.seed(0);
    let mut net = config.init(&device)?;
    let (s, g) = (config.image_size(), config.grid_size);
    let batch = 16;
    let images = Tensor::<4>::random([batch, 3, s, s], Distribution::Normal(0.0, 1.0), &device);
    let voxels = Tensor::<5>::random([batch, 1, g, g, g], Distribution::Bernoulli(0.3), &device);
    let templates = clouds(batch, 1024, 1);
    let refs: Vec<&[[f32; 3]]> = templates.iter().map(Vec::as_slice).collect();
    let basis = FfdBasis::from_templates(&refs, [3, 3, 3], &device)?;
    let target = Tensor::<3>::random([batch, 1024, 3], Distribution::Uniform(-0.5, 0.5), &device);
    let mut optimizer = AdamConfig::new().with_beta_1(0.95).with_epsilon(1e-8).init();
    let mut failed = None;
    timing::time_case("training step, batch 16 (fwd + Chamfer + bwd + Adam)", 1, 8, 30.0, || {
        let offsets = net.forward(images.clone(), voxels.clone());
        match chamfer_deformation_loss(offsets, &basis, target.clone()) {
            Ok(d) => {
                let grads = GradientsParams::from_grads(d.loss.backward(), &net);
                net = optimizer.step(5e-4, net.clone(), grads);
            }
            Err(e) => failed = Some(e),
        }
    });
    if let Some(e) = failed {
        return Err(e);
    }
    // Where the step's time goes: the image trunk alone, forward and backward.
    timing::time_case("  of which image trunk, batch 16, fwd + bwd", 1, 8, 20.0, || {
        let _ = net.trunk.forward(images.clone()).sum().backward();
    });

    timing::time_case("  of which voxel encoder, batch 16, fwd + bwd", 1, 8, 20.0, || {
        let levels = net.voxels.forward(voxels.clone());
        let _ = levels.last.sum().backward();
    });
    let levels = net.voxels.forward(voxels.clone());
    let z = Tensor::<2>::random([batch, net.image_fc.weight.dims()[1]], Distribution::Normal(0.0, 1.0), &device);
    timing::time_case("  of which decoder + head, batch 16, fwd + bwd", 1, 8, 20.0, || {
        let fused = deformnet::model::fuse_tiled(levels.last.clone().detach(), z.clone());
        let skips: Vec<Tensor<5>> = levels.skips.iter().map(|t| t.clone().detach()).collect();
        let _ = net.head.forward(net.decoder.forward(fused, &skips)).sum().backward();
    });
    timing::time_case("  forward only, batch 16 (autodiff graph, no backward)", 1, 8, 20.0, || {
        drop(net.forward(images.clone(), voxels.clone()).into_data());
    });

    let plain = net.valid();
    let dense = clouds(1, 16384, 2);
    let dense_basis = FfdBasis::from_template(&dense[0], [3, 3, 3], &Device::flex())?;
    let image = images.inner().narrow(0, 0, 1);
    let voxel = voxels.inner().narrow(0, 0, 1);
    let mut failed = None;
    timing::time_case("inference, batch 1 (offsets + 16384 deformed points)", 2, 20, 10.0, || {
        match dense_basis.deform_grid(plain.forward(image.clone(), voxel.clone())) {
            Ok(points) => drop(points.into_data()),
            Err(e) => failed = Some(e),
        }
    });
    failed.map_or(Ok(()), Err)
}
