use burn::module::Param;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Distribution, TensorData};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::geometry::Vec3;
use crate::model::chamfer_deformation_loss;
use crate::ops::ffd::FfdBasis;
use crate::ops::host::{read_scalar, read_vec};

/// A config small enough to train in a test: the small trunk, four-channel 3D levels.
fn tiny() -> DeformNetConfig {
    DeformNetConfig::new(InceptionTrunkConfig::small(), 8, vec![4, 8, 8], vec![2, 2, 2], 8, vec![8, 4])
}

fn inputs(config: &DeformNetConfig, batch: usize, device: &Device) -> (Tensor<4>, Tensor<5>) {
    let s = config.image_size();
    let g = config.grid_size;
    let images = Tensor::random([batch, 3, s, s], Distribution::Normal(0.0, 1.0), device);
    let voxels = Tensor::random([batch, 1, g, g, g], Distribution::Bernoulli(0.3), device);
    (images, voxels)
}

fn cloud(n: usize, seed: u64) -> Vec<Vec3> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|_| [0, 1, 2].map(|_| rng.random_range(-0.5f32..0.5))).collect()
}

#[test]
fn offsets_have_the_lattice_shape_in_both_configs() {
    let device = Device::flex();
    for (config, batch) in [(DeformNetConfig::small(), 2), (DeformNetConfig::paper(), 1)] {
        let net = config.init(&device).unwrap();
        let (images, voxels) = inputs(&config, batch, &device);
        assert_eq!(net.forward(images, voxels).dims(), [batch, 4, 4, 4, 3], "{config:?}");
    }
    let mut no_skips = DeformNetConfig::small().with_skips(false);
    no_skips.decoder_channels = vec![16, 8, 4];
    let net = no_skips.init(&device).unwrap();
    let (images, voxels) = inputs(&no_skips, 1, &device);
    assert_eq!(net.forward(images, voxels).dims(), [1, 4, 4, 4, 3]);
    // Three decoder levels from 4^3 end at 32^3: the head pools by 8.
    assert_eq!(net.head.conv.weight.dims(), [3, 4, 8, 8, 8]);
}

#[test]
fn configs_that_do_not_fit_together_are_refused() {
    let device = Device::flex();
    let mut strides = DeformNetConfig::small();
    strides.voxel_strides = vec![2, 2, 1];
    let e = strides.init(&device).expect_err("an error").to_string();
    assert!(e.contains("voxel strides") && e.contains("8^3"), "{e}");
    let mut skips = DeformNetConfig::small();
    skips.decoder_channels = vec![16, 8, 4];
    let e = skips.init(&device).expect_err("an error").to_string();
    assert!(e.contains("skips"), "{e}");
    let mut feature = DeformNetConfig::small();
    feature.image_feature = 0;
    assert!(feature.init(&device).is_err());
}

/// With a zero head the offsets vanish and the FFD returns the template itself.
#[test]
fn zero_offsets_give_back_the_template() {
    let device = Device::flex();
    let mut net = DeformNetConfig::small().init(&device).unwrap();
    let w = net.head.conv.weight.dims();
    net.head.conv.weight = Param::from_tensor(Tensor::zeros(w, &device));
    let b = net.head.conv.bias.as_ref().unwrap().dims();
    net.head.conv.bias = Some(Param::from_tensor(Tensor::zeros(b, &device)));
    let templates = [cloud(100, 1), cloud(100, 2)];
    let refs: Vec<&[Vec3]> = templates.iter().map(|t| t.as_slice()).collect();
    let basis = FfdBasis::from_templates(&refs, [3, 3, 3], &device).unwrap();
    let (images, voxels) = inputs(&DeformNetConfig::small(), 2, &device);
    let points = basis.deform_grid(net.forward(images, voxels)).unwrap();
    let got: Vec<f32> = read_vec("test", points).unwrap();
    let want: Vec<f32> = templates.iter().flatten().flatten().copied().collect();
    let worst = got.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    assert!(worst < 1e-5, "worst deviation from the template {worst}");
}

/// One fixed batch, whose targets are the templates under a smooth deformation the lattice can
/// express. Measured: 0.0166 at the start, 0.0011 after 20 steps, 0.00043 after 40; 60 steps take
/// the Chamfer loss well below a quarter of its start.
#[test]
fn overfits_one_batch() {
    let device = Device::flex().autodiff();
    let config = tiny();
    let mut net = crate::backend::init_seeded(&device, 3, || config.init(&device)).unwrap();
    let templates = [cloud(256, 5), cloud(256, 6)];
    let refs: Vec<&[Vec3]> = templates.iter().map(|t| t.as_slice()).collect();
    let basis = FfdBasis::from_templates(&refs, [3, 3, 3], &device).unwrap();
    let target: Vec<f32> =
        templates.iter().flatten().flat_map(|p| [1.3 * p[0], p[1] + 0.1 * p[0] * p[0], 0.8 * p[2]]).collect();
    let target = Tensor::<3>::from_data(TensorData::new(target, [2, 256, 3]), &device);
    let (images, voxels) = inputs(&config, 2, &device);
    let mut optimizer = AdamConfig::new().with_beta_1(0.95).with_epsilon(1e-8).init();
    let mut losses = Vec::new();
    for _ in 0..60 {
        let offsets = net.forward(images.clone(), voxels.clone());
        let loss = chamfer_deformation_loss(offsets, &basis, target.clone()).unwrap().loss;
        losses.push(read_scalar("test", loss.clone()).unwrap());
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        net = optimizer.step(2e-3, net, grads);
    }
    let (start, end) = (losses[0], *losses.last().unwrap());
    assert!(end < 0.25 * start, "Chamfer {start} -> {end}");
}

/// The same weights and inputs give the same offsets on ndarray, flex and wgpu.
#[test]
fn backends_agree_on_the_forward() {
    let flex = Device::flex();
    let config = tiny();
    let net = crate::backend::init_seeded(&flex, 8, || config.init(&flex)).unwrap();
    let (images, voxels) = inputs(&config, 2, &flex);
    let want: Vec<f32> = read_vec("test", net.forward(images.clone(), voxels.clone())).unwrap();
    #[allow(deprecated)]
    let mut others = vec![("ndarray", Device::ndarray())];
    if let Some(w) = crate::backend::test_wgpu_device() {
        others.push(("wgpu", w));
    }
    for (name, device) in others {
        let moved = net.clone().to_device(&device);
        let out = moved.forward(images.clone().to_device(&device), voxels.clone().to_device(&device));
        let got: Vec<f32> = read_vec("test", out).unwrap();
        let worst = got.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        let scale = want.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        assert!(worst <= 1e-3 * scale.max(1e-3), "{name}: worst difference {worst} (offsets up to {scale})");
    }
}
