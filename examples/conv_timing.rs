//! Times the 3D convolutions of DeformNet's `small` config and of the reference network, and the
//! reference network's 2D image encoder and a few Inception layers, burn's op against
//! `deformnet::ops::conv` (the direct kernels of `deformnet-kernels`), forward and forward +
//! backward, flex, batch 16: `cargo run --example conv_timing [-- FILTER]` (FILTER: a substring of
//! the layer name; `CONV_TIMING_ONLY=ours` or `=burn` times one side only).

#[path = "../benches/ops/timing.rs"]
mod timing;

use burn::tensor::module::{conv_transpose3d, conv2d, conv3d};
use burn::tensor::ops::{ConvOptions, ConvTransposeOptions};
use burn::tensor::{Device, Distribution, Tensor};
use deformnet::ops::conv::{self, Layout, TransposeGeometry};

struct Layer {
    name: &'static str,
    transposed: bool,
    channels: [usize; 2],
    size: usize,
    kernel: usize,
    stride: usize,
    padding: usize,
}

const fn layer(
    name: &'static str,
    transposed: bool,
    channels: [usize; 2],
    size: usize,
    k: usize,
    s: usize,
    p: usize,
) -> Layer {
    Layer { name, transposed, channels, size, kernel: k, stride: s, padding: p }
}

const LAYERS: [Layer; 10] = [
    layer("small enc 1->8 k3 s2, 32^3", false, [1, 8], 32, 3, 2, 1),
    layer("small enc 8->16 k3 s2, 16^3", false, [8, 16], 16, 3, 2, 1),
    layer("small dec 32->16 k3 s1, 8^3", false, [32, 16], 8, 3, 1, 1),
    layer("small dec 16->8 k3 s1, 16^3", false, [16, 8], 16, 3, 1, 1),
    layer("small head 8->3 k4 s4, 16^3", false, [8, 3], 16, 4, 4, 0),
    layer("small up 32->16 k4 s2, 4^3", true, [32, 16], 4, 4, 2, 1),
    layer("small up 16->8 k4 s2, 8^3", true, [16, 8], 8, 4, 2, 1),
    layer("ref conv 32->16 k3 s1, 32^3", false, [32, 16], 32, 3, 1, 1),
    layer("ref up 32->16 k4 s2, 16^3", true, [32, 16], 16, 4, 2, 1),
    layer("ref conv 1->16 k3 s1, 32^3", false, [1, 16], 32, 3, 1, 1),
];

/// 2D layers: (name, [in, out] channels, side, kernel, stride, padding).
const LAYERS_2D: [(&str, [usize; 2], usize, usize, usize, usize); 8] = [
    ("2d ref img 3->32 k3 s2, 128^2", [3, 32], 128, 3, 2, 1),
    ("2d ref img 32->64 k3 s2, 64^2", [32, 64], 64, 3, 2, 1),
    ("2d ref img 64->128 k3 s2, 32^2", [64, 128], 32, 3, 2, 1),
    ("2d ref img 128->256 k3 s2, 16^2", [128, 256], 16, 3, 2, 1),
    ("2d ref img 256->256 k3 s2, 8^2", [256, 256], 8, 3, 2, 1),
    ("2d small stem 3->32 k5 s2, 64^2", [3, 32], 64, 5, 2, 2),
    ("2d small 1x1 64->16, 16^2", [64, 16], 16, 1, 1, 0),
    ("2d small 3x3 16->24, 16^2", [16, 24], 16, 3, 1, 1),
];

fn time_2d(filter: &str, device: &Device) {
    let only = std::env::var("CONV_TIMING_ONLY").unwrap_or_default();
    for &(name, [ci, co], size, k, s, p) in LAYERS_2D.iter().filter(|l| l.0.contains(filter)) {
        let x = Tensor::<4>::random([16, ci, size, size], Distribution::Uniform(-1.0, 1.0), device);
        let w = Tensor::<4>::random([co, ci, k, k], Distribution::Uniform(-0.1, 0.1), device).require_grad();
        let b = Tensor::<1>::zeros([co], device).require_grad();
        let burn_op = |x: Tensor<4>| conv2d(x, w.clone(), Some(b.clone()), ConvOptions::new([s; 2], [p; 2], [1; 2], 1));
        let ours = |x: Tensor<4>| {
            conv::conv2d(x, w.clone(), Some(b.clone()), [s; 2], [p; 2], Layout::ChannelsFirst).expect("shapes")
        };
        for (who, fwd) in [("burn", &burn_op as &dyn Fn(Tensor<4>) -> Tensor<4>), ("ours", &ours)] {
            if !who.contains(&only) {
                continue;
            }
            timing::time_case(&format!("{name} {who} fwd"), 1, 5, 10.0, || {
                let _ = fwd(x.clone()).inner().into_data();
            });
            timing::time_case(&format!("{name} {who} fwd+bwd"), 1, 5, 10.0, || {
                let x = x.clone().require_grad();
                let _ = fwd(x.clone()).sum().backward();
            });
        }
    }
}

fn main() {
    let allocator = timing::steady_state_allocator();
    let filter = std::env::args().nth(1).unwrap_or_default();
    println!("3D convolutions, batch 16, flex, {} threads, {allocator}", deformnet::backend::cpu_threads());
    println!("{:<52} {:>10} {:>10} {:>10}", "case", "median ms", "min ms", "samples");
    let device = Device::flex().autodiff();
    device.seed(0);
    time_2d(&filter, &device);
    for l in LAYERS.iter().filter(|l| l.name.contains(&filter)) {
        let [ci, co] = l.channels;
        let (k, s, p) = (l.kernel, l.stride, l.padding);
        let x = Tensor::<5>::random([16, ci, l.size, l.size, l.size], Distribution::Uniform(-1.0, 1.0), &device);
        let w_dims = if l.transposed { [ci, co, k, k, k] } else { [co, ci, k, k, k] };
        let w = Tensor::<5>::random(w_dims, Distribution::Uniform(-0.1, 0.1), &device).require_grad();
        let b = Tensor::<1>::zeros([co], &device).require_grad();
        let burn_op = |x: Tensor<5>| {
            if l.transposed {
                conv_transpose3d(
                    x,
                    w.clone(),
                    Some(b.clone()),
                    ConvTransposeOptions::new([s; 3], [p; 3], [0; 3], [1; 3], 1),
                )
            } else {
                conv3d(x, w.clone(), Some(b.clone()), ConvOptions::new([s; 3], [p; 3], [1; 3], 1))
            }
        };
        let ours_in = |x: Tensor<5>, layout: Layout| {
            if l.transposed {
                let g = TransposeGeometry { stride: [s; 3], padding: [p; 3], padding_out: [0; 3] };
                conv::conv_transpose3d(x, w.clone(), Some(b.clone()), g, layout).expect("shapes")
            } else {
                conv::conv3d(x, w.clone(), Some(b.clone()), [s; 3], [p; 3], layout).expect("shapes")
            }
        };
        let ours = |x: Tensor<5>| ours_in(x, Layout::ChannelsFirst);
        // x is permuted (and copied) once per call, outside the kernels: a network that keeps
        // its activations channels-last pays nothing for it.
        let x_last = x.clone().permute([0, 2, 3, 4, 1]).inner().into_data();
        let x_last = Tensor::<5>::from_data(x_last, &device);
        let ours_last = |x: Tensor<5>| ours_in(x, Layout::ChannelsLast);
        let only = std::env::var("CONV_TIMING_ONLY").unwrap_or_default();
        let cases: [(&str, &dyn Fn(Tensor<5>) -> Tensor<5>, &Tensor<5>); 3] =
            [("burn", &burn_op, &x), ("ours", &ours, &x), ("ours-last", &ours_last, &x_last)];
        for (who, fwd, x) in cases {
            if !who.contains(&only) {
                continue;
            }
            timing::time_case(&format!("{} {who} fwd", l.name), 1, 5, 10.0, || {
                let _ = fwd(x.clone()).inner().into_data();
            });
            timing::time_case(&format!("{} {who} fwd+bwd", l.name), 1, 5, 10.0, || {
                let x = x.clone().require_grad();
                let _ = fwd(x.clone()).sum().backward();
            });
        }
    }
}
