//! Where the networks' time goes, on flex: `cargo bench --bench net_parts [-- WORD...]` (the
//! cases whose names contain every WORD, e.g. `deformnet small` or `netsmall`).
//!
//! - DeformNet's `small` and `paper` configs at batch 16, part by part (image trunk, voxel
//!   encoder, decoder and head, each forward + backward; the forward alone), on random inputs of
//!   the config's sizes. The whole training step and inference: `cargo bench --bench net --
//!   deformnet`.
//! - The quarter-width reference network (`netsmall`, batch 4, the weights and inputs of
//!   `tests/refdata`): forward, its parts and a few of its layers, forward + loss + backward, a
//!   full Adam training step, and one conv3d 16 -> 16 at 32^3 forward + backward. PyTorch's
//!   figures for the same network are in `tests/refdata/README.md`; the full-width network is
//!   `cargo bench --bench net -- reference`, beside PyTorch by `benches/run.sh`.

#[path = "net/step.rs"]
mod step;
#[path = "ops/timing.rs"]
mod timing;

use burn::module::Module;
use burn::nn::PaddingConfig3d;
use burn::nn::conv::Conv3dConfig;
use burn::tensor::{Device, Distribution, Tensor, TensorData};
use deformnet::geometry::vec3s_from_flat;
use deformnet::io::{NpyArray, read_npy_f32};
use deformnet::model::{DeformNetConfig, ReferenceNetConfig, chamfer_deformation_loss, fuse_tiled};
use deformnet::ops::conv::Conv3dFast;
use deformnet::ops::ffd::FfdBasis;
use step::{StepInputs, time_training_step};
use timing::{Filter, time_case};

/// The cases of the quarter-width reference network, in the order they run.
const NETSMALL: [&str; 10] = [
    "netsmall B4 forward, no autodiff",
    "netsmall B4 image encoder (2D convs + fc)",
    "netsmall B4 voxel encoder (3D convs)",
    "netsmall B4 U-Net decoder + FFD head",
    "netsmall B4 up1 ConvTranspose3d 8->4, 16^3 -> 32^3",
    "netsmall B4 dec1 Conv3d 8->4 at 32^3",
    "netsmall B4 head Conv3d 4->3 k8 s8, 32^3 -> 4^3",
    "netsmall B4 forward + loss + backward",
    "netsmall B4 training step (fwd, bwd, Adam)",
    "conv3d 16->16 32^3 k3 s1 B4 forward + backward",
];

/// Runs `f` as the case `name` when the filter keeps it.
fn case(filter: &Filter, name: &str, (warmup, samples, budget): (usize, usize, f64), f: impl FnMut()) {
    if filter.matches(name) {
        time_case(name, warmup, samples, budget, f);
    }
}

fn deformnet_parts(filter: &Filter, name: &str, config: &DeformNetConfig, device: &Device) -> deformnet::Result<()> {
    let parts =
        ["image trunk fwd+bwd", "voxel encoder fwd+bwd", "decoder + head fwd+bwd", "forward only (autodiff graph)"];
    let names = parts.map(|part| format!("deformnet {name} B16 {part}"));
    if !names.iter().any(|n| filter.matches(n)) {
        return Ok(());
    }
    let net = config.init(device)?;
    let (s, g, batch) = (config.image_size(), config.grid_size, 16);
    let images = Tensor::<4>::random([batch, 3, s, s], Distribution::Normal(0.0, 1.0), device);
    let voxels = Tensor::<5>::random([batch, 1, g, g, g], Distribution::Bernoulli(0.3), device);
    let budget = (1, 8, 20.0);
    case(filter, &names[0], budget, || {
        let _ = net.trunk.forward(images.clone()).sum().backward();
    });
    case(filter, &names[1], budget, || {
        let _ = net.voxels.forward(voxels.clone()).last.sum().backward();
    });
    let levels = net.voxels.forward(voxels.clone());
    let z = Tensor::<2>::random([batch, net.image_fc.weight.dims()[1]], Distribution::Normal(0.0, 1.0), device);
    case(filter, &names[2], budget, || {
        let fused = fuse_tiled(levels.last.clone().detach(), z.clone());
        let skips: Vec<Tensor<5>> = levels.skips.iter().map(|t| t.clone().detach()).collect();
        let _ = net.head.forward(net.decoder.forward(fused, &skips)).sum().backward();
    });
    case(filter, &names[3], budget, || {
        drop(net.forward(images.clone(), voxels.clone()).into_data());
    });
    Ok(())
}

fn refdata(name: &str) -> deformnet::Result<NpyArray<f32>> {
    read_npy_f32(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/refdata").join(name))
}

fn tensor<const D: usize>(a: NpyArray<f32>, device: &Device) -> Tensor<D> {
    let shape: [usize; D] = a.shape.clone().try_into().expect("reference array of the expected rank");
    Tensor::from_data(TensorData::new(a.data, shape), device)
}

/// netsmall's forward without autodiff, its parts, and three of its decoder's layers.
fn netsmall_forward(filter: &Filter, net: &deformnet::model::ReferenceNet, image: Tensor<4>, voxels: Tensor<5>) {
    let budget = (2, 20, 5.0);
    case(filter, NETSMALL[0], (2, 20, 10.0), || {
        let _ = net.forward(image.clone(), voxels.clone()).into_data();
    });
    case(filter, NETSMALL[1], budget, || {
        let _ = net.img.forward(image.clone()).into_data();
    });
    case(filter, NETSMALL[2], budget, || {
        let _ = net.vox.forward(voxels.clone()).last.into_data();
    });
    let features = net.vox.forward(voxels.clone());
    let fused = fuse_tiled(features.last.clone(), net.img.forward(image.clone()));
    case(filter, NETSMALL[3], budget, || {
        let _ = net.head.forward(net.decoder.forward(fused.clone(), &features.skips)).into_data();
    });
    let device = image.device();
    let random = |shape: [usize; 5]| Tensor::<5>::random(shape, Distribution::Uniform(-1.0, 1.0), &device);
    // Channels-last, as the decoder keeps its activations.
    let (d2, cat1, d1) = (random([4, 16, 16, 16, 8]), random([4, 32, 32, 32, 8]), random([4, 32, 32, 32, 4]));
    case(filter, NETSMALL[4], budget, || {
        let _ = net.decoder.ups[2].forward_channels_last(d2.clone()).into_data();
    });
    case(filter, NETSMALL[5], budget, || {
        let _ = net.decoder.convs[2].forward_channels_last(cat1.clone()).into_data();
    });
    case(filter, NETSMALL[6], budget, || {
        let _ = net.head.forward(d1.clone()).into_data();
    });
}

fn netsmall(filter: &Filter) -> deformnet::Result<()> {
    if !NETSMALL.iter().any(|n| filter.matches(n)) {
        return Ok(());
    }
    let device = Device::flex().autodiff();
    let weights = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/refdata/netsmall_init_weights.npz");
    let net = ReferenceNetConfig::new(4).init(&device)?.load_torch_npz(weights)?;
    let image: Tensor<4> = tensor(refdata("netsmall_img.npy")?, &device);
    let voxels: Tensor<5> = tensor(refdata("netsmall_vox.npy")?, &device);
    let target: Tensor<3> = tensor(refdata("netsmall_target.npy")?, &device);
    let templates = refdata("netsmall_tmpl.npy")?;
    let n = templates.shape[1];
    let items: Vec<Vec<_>> = templates.data.chunks_exact(n * 3).map(vec3s_from_flat).collect();
    let refs: Vec<&[_]> = items.iter().map(Vec::as_slice).collect();
    let basis = FfdBasis::from_templates(&refs, [3, 3, 3], &device)?;

    netsmall_forward(filter, &net.valid(), image.clone().inner(), voxels.clone().inner());
    let loss = || chamfer_deformation_loss(net.forward(image.clone(), voxels.clone()), &basis, target.clone());
    case(filter, NETSMALL[7], (2, 20, 15.0), || {
        let _ = loss().expect("loss").loss.backward();
    });
    let name = NETSMALL[8];
    if filter.matches(name) {
        let step = StepInputs { image, voxels, basis: &basis, target };
        time_training_step(name, net, |m, i, v| m.forward(i, v), &step, &device, (2, 20, 15.0))?;
    }

    let conv = Conv3dConfig::new([16, 16], [3; 3]).with_padding(PaddingConfig3d::Explicit(1, 1, 1)).init(&device);
    let x = Tensor::<5>::random([4, 16, 32, 32, 32], Distribution::Uniform(-1.0, 1.0), &device).require_grad();
    case(filter, NETSMALL[9], (2, 20, 15.0), || {
        let grads = conv.forward_fast(x.clone()).sum().backward();
        let _ = x.grad(&grads).expect("input gradient").into_data();
    });
    Ok(())
}

fn main() -> deformnet::Result<()> {
    let allocator = timing::steady_state_allocator();
    let filter = Filter::from_args();
    println!("flex, {} threads, {allocator}", deformnet::backend::cpu_threads());
    timing::print_header();
    let device = Device::flex().autodiff();
    device.seed(0);
    deformnet_parts(&filter, "small", &DeformNetConfig::small(), &device)?;
    deformnet_parts(&filter, "paper", &DeformNetConfig::paper(), &device)?;
    netsmall(&filter)
}
