//! Times the quarter-width reference network (`netsmall`, batch 4) on flex: forward, forward +
//! backward, and a full Adam training step, plus one conv3d 16 -> 16 at 32^3 (k3 s1 p1, batch 4)
//! forward + backward: `cargo run --example refnet_timing`. PyTorch's figures for the same
//! network are in `tests/refdata/README.md` (2 threads: training step 141 ms, forward 23.1 ms).
//! The full-width network (`net`, 3.68M parameters) is timed by `cargo bench --bench net --
//! reference`, beside PyTorch by `benches/run.sh`.
//! Under the dev profile the dependencies (burn) are at opt-level 3, this crate at 1.

#[path = "../benches/net/step.rs"]
mod step;
#[path = "../benches/ops/timing.rs"]
mod timing;

use burn::module::Module;
use burn::nn::PaddingConfig3d;
use burn::nn::conv::Conv3dConfig;
use burn::tensor::{Device, Distribution, Tensor, TensorData};
use deformnet::geometry::vec3s_from_flat;
use deformnet::io::{NpyArray, read_npy_f32};
use deformnet::model::{ReferenceNetConfig, chamfer_deformation_loss};
use deformnet::ops::conv::Conv3dFast;
use deformnet::ops::ffd::FfdBasis;
use step::{StepInputs, time_training_step};

fn refdata(name: &str) -> deformnet::Result<NpyArray<f32>> {
    read_npy_f32(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/refdata").join(name))
}

fn tensor<const D: usize>(a: NpyArray<f32>, device: &Device) -> Tensor<D> {
    let shape: [usize; D] = a.shape.clone().try_into().expect("reference array of the expected rank");
    Tensor::from_data(TensorData::new(a.data, shape), device)
}

fn main() -> deformnet::Result<()> {
    let allocator = timing::steady_state_allocator();
    println!("flex, {} threads, {allocator}", deformnet::backend::cpu_threads());
    println!("{:<52} {:>10} {:>10} {:>10}", "case", "median ms", "min ms", "samples");
    let device = Device::flex().autodiff();
    let net = ReferenceNetConfig::new(4).init(&device)?.load_torch_npz(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/refdata/netsmall_init_weights.npz"),
    )?;
    let image: Tensor<4> = tensor(refdata("netsmall_img.npy")?, &device);
    let voxels: Tensor<5> = tensor(refdata("netsmall_vox.npy")?, &device);
    let target: Tensor<3> = tensor(refdata("netsmall_target.npy")?, &device);
    let templates = refdata("netsmall_tmpl.npy")?;
    let n = templates.shape[1];
    let items: Vec<Vec<_>> = templates.data.chunks_exact(n * 3).map(vec3s_from_flat).collect();
    let refs: Vec<&[_]> = items.iter().map(Vec::as_slice).collect();
    let basis = FfdBasis::from_templates(&refs, [3, 3, 3], &device)?;

    let plain = net.clone().valid();
    let (image_plain, voxels_plain) = (image.clone().inner(), voxels.clone().inner());
    timing::time_case("netsmall B4 forward, no autodiff", 2, 20, 10.0, || {
        let _ = plain.forward(image_plain.clone(), voxels_plain.clone()).into_data();
    });
    // Where the forward's time goes.
    timing::time_case("  image encoder (2D convs + fc)", 2, 20, 5.0, || {
        let _ = plain.img.forward(image_plain.clone()).into_data();
    });
    timing::time_case("  voxel encoder (3D convs)", 2, 20, 5.0, || {
        let _ = plain.vox.forward(voxels_plain.clone()).last.into_data();
    });
    let z = plain.img.forward(image_plain.clone());
    let features = plain.vox.forward(voxels_plain.clone());
    let fused = deformnet::model::fuse_tiled(features.last.clone(), z);
    timing::time_case("  U-Net decoder + FFD head", 2, 20, 5.0, || {
        let _ = plain.head.forward(plain.decoder.forward(fused.clone(), &features.skips)).into_data();
    });
    let inner = device.clone().inner();
    let random = |shape: [usize; 5]| Tensor::<5>::random(shape, Distribution::Uniform(-1.0, 1.0), &inner);
    // Channels-last, as the decoder keeps its activations.
    let (d2, cat1, d1) = (random([4, 16, 16, 16, 8]), random([4, 32, 32, 32, 8]), random([4, 32, 32, 32, 4]));
    timing::time_case("    up1 ConvTranspose3d 8->4, 16^3 -> 32^3", 2, 20, 5.0, || {
        let _ = plain.decoder.ups[2].forward_channels_last(d2.clone()).into_data();
    });
    timing::time_case("    dec1 Conv3d 8->4 at 32^3", 2, 20, 5.0, || {
        let _ = plain.decoder.convs[2].forward_channels_last(cat1.clone()).into_data();
    });
    timing::time_case("    head Conv3d 4->3 k8 s8, 32^3 -> 4^3", 2, 20, 5.0, || {
        let _ = plain.head.forward(d1.clone()).into_data();
    });
    let loss = || chamfer_deformation_loss(net.forward(image.clone(), voxels.clone()), &basis, target.clone());
    timing::time_case("netsmall B4 forward + loss + backward", 2, 20, 15.0, || {
        let _ = loss().expect("loss").loss.backward();
    });
    let step = StepInputs { image: image.clone(), voxels: voxels.clone(), basis: &basis, target: target.clone() };
    let name = "netsmall B4 training step (fwd, bwd, Adam)";
    time_training_step(name, net.clone(), |m, i, v| m.forward(i, v), &step, &device, (2, 20, 15.0))?;

    let conv = Conv3dConfig::new([16, 16], [3; 3]).with_padding(PaddingConfig3d::Explicit(1, 1, 1)).init(&device);
    let x = Tensor::<5>::random([4, 16, 32, 32, 32], Distribution::Uniform(-1.0, 1.0), &device).require_grad();
    timing::time_case("conv3d 16->16 32^3 k3 s1 B4 forward + backward", 2, 20, 15.0, || {
        let grads = conv.forward_fast(x.clone()).sum().backward();
        let _ = x.grad(&grads).expect("input gradient").into_data();
    });
    Ok(())
}
