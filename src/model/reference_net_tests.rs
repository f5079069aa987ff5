//! The reference network against the independent PyTorch `netsmall` files of `tests/refdata`.
//!
//! Relative error of an array against its reference: `max_i |a_i - b_i| / max(max_i |b_i|, 1e-30)`,
//! the largest difference over the reference's largest magnitude (per array, per gradient key).

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Tensor, TensorData};

use super::*;
use crate::geometry::vec3s_from_flat;
use crate::io::{NpyArray, read_npy_f32};
use crate::model::chamfer_deformation_loss;
use crate::ops::ffd::FfdBasis;
use crate::testing::refdata;

/// Loss of the initial weights (float64, PyTorch).
const LOSS_INIT: f64 = 0.013197695836424828;
/// Losses before Adam steps 1, 2, 3 and after the third.
const ADAM_LOSSES: [f64; 4] = [0.013197696, 0.012284767, 0.012345603, 0.012191652];

fn npy(name: &str) -> NpyArray<f32> {
    read_npy_f32(refdata(name)).unwrap()
}

fn tensor<const D: usize>(a: NpyArray<f32>, device: &Device) -> Tensor<D> {
    let shape: [usize; D] = a.shape.clone().try_into().unwrap();
    Tensor::from_data(TensorData::new(a.data, shape), device)
}

fn host<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.try_into_vec_as::<f32>().unwrap()
}

fn relative_error(a: &[f32], b: &[f32]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(0.0f64, |m, &v| m.max(f64::from(v).abs())).max(1e-30);
    a.iter().zip(b).map(|(&x, &y)| (f64::from(x) - f64::from(y)).abs()).fold(0.0, f64::max) / scale
}

struct Batch {
    image: Tensor<4>,
    voxels: Tensor<5>,
    basis: FfdBasis,
    target: Tensor<3>,
}

fn batch(device: &Device) -> Batch {
    let templates = npy("netsmall_tmpl.npy");
    let n = templates.shape[1];
    let items: Vec<Vec<_>> = templates.data.chunks_exact(n * 3).map(vec3s_from_flat).collect();
    let refs: Vec<&[_]> = items.iter().map(Vec::as_slice).collect();
    Batch {
        image: tensor(npy("netsmall_img.npy"), device),
        voxels: tensor(npy("netsmall_vox.npy"), device),
        basis: FfdBasis::from_templates(&refs, [3, 3, 3], device).unwrap(),
        target: tensor(npy("netsmall_target.npy"), device),
    }
}

fn netsmall(device: &Device) -> ReferenceNet {
    ReferenceNetConfig::new(4).init(device).unwrap().load_torch_npz(refdata("netsmall_init_weights.npz")).unwrap()
}

fn check_dp(dp: Tensor<5>, tolerance: f64, what: &str) {
    assert_eq!(dp.dims(), [4, 4, 4, 4, 3]);
    let err = relative_error(&host(dp), &npy("netsmall_dP_init_b4.npy").data);
    assert!(err < tolerance, "{what}: dP relative error {err:.3e} >= {tolerance:e}");
}

#[test]
fn loads_every_reference_weight() {
    let device = Device::flex();
    let net = netsmall(&device);
    assert_eq!(net.num_params(), 235_251);
    let file = TorchStateDict::read(refdata("netsmall_init_weights.npz")).unwrap();
    let back = TorchStateDict::from_module(&net, ReferenceNet::torch_key).unwrap();
    assert_eq!(back.arrays().len(), file.arrays().len());
    for (key, array) in file.arrays() {
        assert_eq!(back.get(key), Some(array), "{key}");
    }
}

#[test]
fn full_width_has_the_reference_parameter_count() {
    // Shapes only: parameters initialise lazily, so nothing is allocated.
    let net = ReferenceNetConfig::new(1).init(&Device::flex()).unwrap();
    assert_eq!(net.num_params(), 3_681_987);
    assert!(ReferenceNetConfig::new(0).init(&Device::flex()).is_err());
    assert!(ReferenceNetConfig::new(17).init(&Device::flex()).is_err());
}

#[test]
fn wrong_width_is_a_shape_error_naming_file_and_key() {
    let err = ReferenceNetConfig::new(2)
        .init(&Device::flex())
        .unwrap()
        .load_torch_npz(refdata("netsmall_init_weights.npz"))
        .unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("netsmall_init_weights.npz") && text.contains("key `img.c1.weight` has shape [8, 3, 3, 3]"),
        "{text}"
    );
}

#[test]
fn torch_keys_of_every_module() {
    let key = |p: &str| ReferenceNet::torch_key(p);
    assert_eq!(key("img.convs.4.bias").as_deref(), Some("img.c5.bias"));
    assert_eq!(key("img.fc.weight").as_deref(), Some("img_fc.weight"));
    assert_eq!(key("vox.convs.0.weight").as_deref(), Some("vox.e1.weight"));
    assert_eq!(key("decoder.bottleneck.weight").as_deref(), Some("bott.weight"));
    assert_eq!(key("decoder.ups.0.weight").as_deref(), Some("up3.weight"));
    assert_eq!(key("decoder.convs.2.bias").as_deref(), Some("dec1.bias"));
    assert_eq!(key("head.conv.weight").as_deref(), Some("head.weight"));
    assert_eq!(key("decoder.ups.x.weight"), None);
    assert_eq!(key("decoder.ups.3.weight"), None);
    assert_eq!(key("other.weight"), None);
}

#[test]
fn forward_and_loss_match_pytorch_on_flex() {
    let device = Device::flex();
    let (net, b) = (netsmall(&device), batch(&device));
    let dp = net.forward(b.image, b.voxels);
    check_dp(dp.clone(), 1e-4, "flex");
    let out = chamfer_deformation_loss(dp, &b.basis, b.target).unwrap();
    let pred_err = relative_error(&host(out.points), &npy("netsmall_pred_init_b4.npy").data);
    let loss = f64::from(host(out.loss)[0]);
    let loss_err = (loss - LOSS_INIT).abs() / LOSS_INIT;
    assert!(pred_err < 1e-4, "deformed points relative error {pred_err:.3e}");
    assert!(loss_err < 1e-5, "loss {loss} vs {LOSS_INIT}");
}

#[test]
fn every_gradient_matches_pytorch_on_flex() {
    let device = Device::flex().autodiff();
    let (net, b) = (netsmall(&device), batch(&device));
    let out = chamfer_deformation_loss(net.forward(b.image, b.voxels), &b.basis, b.target).unwrap();
    let grads = TorchStateDict::gradients(&net, &out.loss.backward(), ReferenceNet::torch_key).unwrap();
    let reference = TorchStateDict::read(refdata("netsmall_grads_step0.npz")).unwrap();
    assert_eq!(grads.arrays().len(), reference.arrays().len());
    let (mut worst_key, mut worst) = (String::new(), 0.0);
    for (key, want) in reference.arrays() {
        let got = grads.get(key).unwrap_or_else(|| panic!("no gradient for {key}"));
        assert_eq!(got.shape, want.shape, "{key}");
        let err = relative_error(&got.data, &want.data);
        if err >= worst {
            (worst_key, worst) = (key.clone(), err);
        }
    }
    assert!(worst < 1e-3, "gradient of {worst_key}: relative error {worst:.3e}");
}

#[test]
fn three_adam_steps_match_pytorch_on_flex() {
    let device = Device::flex().autodiff();
    let (mut net, b) = (netsmall(&device), batch(&device));
    let mut optim = AdamConfig::new().with_beta_1(0.95).with_beta_2(0.999).with_epsilon(1e-8).init();
    let mut losses = Vec::new();
    for step in 0..=3 {
        let out = chamfer_deformation_loss(net.forward(b.image.clone(), b.voxels.clone()), &b.basis, b.target.clone())
            .unwrap();
        losses.push(f64::from(host(out.loss.clone())[0]));
        if step < 3 {
            let grads = GradientsParams::from_grads(out.loss.backward(), &net);
            net = optim.step(5e-4, net, grads);
        }
    }
    for (i, (got, want)) in losses.iter().zip(ADAM_LOSSES).enumerate() {
        assert!((got - want).abs() / want < 1e-4, "loss {i}: {got} vs {want}");
    }
}

#[test]
fn forward_matches_pytorch_on_ndarray() {
    #[allow(deprecated)]
    let device = Device::ndarray();
    let (net, b) = (netsmall(&device), batch(&device));
    check_dp(net.forward(b.image, b.voxels), 1e-4, "ndarray");
}

#[test]
fn forward_matches_pytorch_on_wgpu() {
    let Some(device) = crate::backend::test_wgpu_device() else {
        return;
    };
    let (net, b) = (netsmall(&device), batch(&device));
    check_dp(net.forward(b.image, b.voxels), 1e-3, "wgpu");
}
