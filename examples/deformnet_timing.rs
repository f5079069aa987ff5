//! Where a DeformNet training step's time goes on flex, part by part (image trunk, voxel encoder,
//! decoder and head, forward alone): `cargo run --example deformnet_timing [-- paper]`. The whole
//! training step and inference are `cargo bench --bench net -- deformnet`. Random inputs of the
//! config's sizes; under the dev profile the dependencies (burn) are at opt-level 3, this crate at 1.

#[path = "../benches/ops/timing.rs"]
mod timing;

use burn::tensor::{Device, Distribution, Tensor};
use deformnet::model::DeformNetConfig;

fn main() -> deformnet::Result<()> {
    let allocator = timing::steady_state_allocator();
    let paper = std::env::args().any(|a| a == "paper");
    let (name, config) = if paper { ("paper", DeformNetConfig::paper()) } else { ("small", DeformNetConfig::small()) };
    println!("DeformNet {name}, flex, {} threads, {allocator}", deformnet::backend::cpu_threads());
    println!("{:<52} {:>10} {:>10} {:>10}", "case", "median ms", "min ms", "samples");
    let device = Device::flex().autodiff();
    device.seed(0);
    let net = config.init(&device)?;
    let (s, g) = (config.image_size(), config.grid_size);
    let batch = 16;
    let images = Tensor::<4>::random([batch, 3, s, s], Distribution::Normal(0.0, 1.0), &device);
    let voxels = Tensor::<5>::random([batch, 1, g, g, g], Distribution::Bernoulli(0.3), &device);
    timing::time_case("image trunk, batch 16, fwd + bwd", 1, 8, 20.0, || {
        let _ = net.trunk.forward(images.clone()).sum().backward();
    });
    timing::time_case("voxel encoder, batch 16, fwd + bwd", 1, 8, 20.0, || {
        let levels = net.voxels.forward(voxels.clone());
        let _ = levels.last.sum().backward();
    });
    let levels = net.voxels.forward(voxels.clone());
    let z = Tensor::<2>::random([batch, net.image_fc.weight.dims()[1]], Distribution::Normal(0.0, 1.0), &device);
    timing::time_case("decoder + head, batch 16, fwd + bwd", 1, 8, 20.0, || {
        let fused = deformnet::model::fuse_tiled(levels.last.clone().detach(), z.clone());
        let skips: Vec<Tensor<5>> = levels.skips.iter().map(|t| t.clone().detach()).collect();
        let _ = net.head.forward(net.decoder.forward(fused, &skips)).sum().backward();
    });
    timing::time_case("forward only, batch 16 (autodiff graph, no backward)", 1, 8, 20.0, || {
        drop(net.forward(images.clone(), voxels.clone()).into_data());
    });
    Ok(())
}
