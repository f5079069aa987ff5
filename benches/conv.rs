//! Convolution benchmarks, layer by layer: the 3D convolutions of DeformNet's `small` config and
//! of the reference network, the reference network's 2D image encoder and a few Inception
//! layers; burn's op against `deformnet::ops::conv` (the direct kernels of `deformnet-kernels`),
//! forward and forward + backward, flex, batch 16:
//! `cargo bench --bench conv [-- WORD...]` (the cases whose names contain every WORD: a layer,
//! a side `burn`, `ours` or `ours-last`, `fwd`, `fwd+bwd`). The networks around these layers:
//! `benches/net.rs` and `benches/net_parts.rs`.

#[path = "ops/timing.rs"]
mod timing;

use burn::tensor::module::{conv_transpose3d, conv2d, conv3d};
use burn::tensor::ops::{ConvOptions, ConvTransposeOptions};
use burn::tensor::{Device, Distribution, Tensor};
use deformnet::ops::conv::{self, Layout, TransposeGeometry};
use timing::Filter;

const BATCH: usize = 16;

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

/// 2D layers (`transposed` is false for all).
const LAYERS_2D: [Layer; 8] = [
    layer("2d ref img 3->32 k3 s2, 128^2", false, [3, 32], 128, 3, 2, 1),
    layer("2d ref img 32->64 k3 s2, 64^2", false, [32, 64], 64, 3, 2, 1),
    layer("2d ref img 64->128 k3 s2, 32^2", false, [64, 128], 32, 3, 2, 1),
    layer("2d ref img 128->256 k3 s2, 16^2", false, [128, 256], 16, 3, 2, 1),
    layer("2d ref img 256->256 k3 s2, 8^2", false, [256, 256], 8, 3, 2, 1),
    layer("2d small stem 3->32 k5 s2, 64^2", false, [3, 32], 64, 5, 2, 2),
    layer("2d small 1x1 64->16, 16^2", false, [64, 16], 16, 1, 1, 0),
    layer("2d small 3x3 16->24, 16^2", false, [16, 24], 16, 3, 1, 1),
];

/// The two cases of one side of one layer.
fn case_names(layer: &str, side: &str) -> [String; 2] {
    [format!("{layer} {side} fwd"), format!("{layer} {side} fwd+bwd")]
}

/// Whether the filter keeps any case of `layer` on one of `sides`.
fn wanted(filter: &Filter, layer: &str, sides: &[&str]) -> bool {
    sides.iter().flat_map(|side| case_names(layer, side)).any(|name| filter.matches(&name))
}

/// Times `fwd` on `x` (the output read back) and forward + backward (x's gradient included).
fn time_side<const D: usize>(
    filter: &Filter,
    layer: &str,
    side: &str,
    x: &Tensor<D>,
    fwd: &dyn Fn(Tensor<D>) -> Tensor<D>,
) {
    let [forward, both] = case_names(layer, side);
    if filter.matches(&forward) {
        timing::time_case(&forward, 1, 5, 10.0, || {
            let _ = fwd(x.clone()).inner().into_data();
        });
    }
    if filter.matches(&both) {
        timing::time_case(&both, 1, 5, 10.0, || {
            let x = x.clone().require_grad();
            let _ = fwd(x.clone()).sum().backward();
        });
    }
}

fn time_2d(filter: &Filter, device: &Device) {
    for l in LAYERS_2D.iter().filter(|l| wanted(filter, l.name, &["burn", "ours"])) {
        let ([ci, co], size, k, s, p) = (l.channels, l.size, l.kernel, l.stride, l.padding);
        let x = Tensor::<4>::random([BATCH, ci, size, size], Distribution::Uniform(-1.0, 1.0), device);
        let w = Tensor::<4>::random([co, ci, k, k], Distribution::Uniform(-0.1, 0.1), device).require_grad();
        let b = Tensor::<1>::zeros([co], device).require_grad();
        let burn_op = |x: Tensor<4>| conv2d(x, w.clone(), Some(b.clone()), ConvOptions::new([s; 2], [p; 2], [1; 2], 1));
        let ours = |x: Tensor<4>| {
            conv::conv2d(x, w.clone(), Some(b.clone()), [s; 2], [p; 2], Layout::ChannelsFirst).expect("shapes")
        };
        time_side(filter, l.name, "burn", &x, &burn_op);
        time_side(filter, l.name, "ours", &x, &ours);
    }
}

fn time_3d(filter: &Filter, l: &Layer, device: &Device) {
    let [ci, co] = l.channels;
    let (k, s, p) = (l.kernel, l.stride, l.padding);
    let x = Tensor::<5>::random([BATCH, ci, l.size, l.size, l.size], Distribution::Uniform(-1.0, 1.0), device);
    let w_dims = if l.transposed { [ci, co, k, k, k] } else { [co, ci, k, k, k] };
    let w = Tensor::<5>::random(w_dims, Distribution::Uniform(-0.1, 0.1), device).require_grad();
    let b = Tensor::<1>::zeros([co], device).require_grad();
    let burn_op = |x: Tensor<5>| {
        if l.transposed {
            let options = ConvTransposeOptions::new([s; 3], [p; 3], [0; 3], [1; 3], 1);
            conv_transpose3d(x, w.clone(), Some(b.clone()), options)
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
    time_side(filter, l.name, "burn", &x, &burn_op);
    time_side(filter, l.name, "ours", &x, &|x| ours_in(x, Layout::ChannelsFirst));
    // x is permuted (and copied) once, outside the timed calls: a network that keeps its
    // activations channels-last pays nothing for it.
    let x_last = Tensor::<5>::from_data(x.permute([0, 2, 3, 4, 1]).inner().into_data(), device);
    time_side(filter, l.name, "ours-last", &x_last, &|x| ours_in(x, Layout::ChannelsLast));
}

fn main() {
    let allocator = timing::steady_state_allocator();
    let filter = Filter::from_args();
    println!("convolutions, batch {BATCH}, flex, {} threads, {allocator}", deformnet::backend::cpu_threads());
    timing::print_header();
    let device = Device::flex().autodiff();
    device.seed(0);
    time_2d(&filter, &device);
    for l in LAYERS.iter().filter(|l| wanted(&filter, l.name, &["burn", "ours", "ours-last"])) {
        time_3d(&filter, l, &device);
    }
}
