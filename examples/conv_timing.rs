//! Times the 3D convolutions of DeformNet's `small` config and of the reference network, burn's
//! op against `deformnet::ops::conv` (the direct kernels of `deformnet-kernels`), forward and forward + backward, flex,
//! batch 16: `cargo run --example conv_timing [-- FILTER]` (FILTER: a substring of the layer name;
//! `CONV_TIMING_ONLY=ours` or `=burn` times one side only).

#[path = "../benches/ops/timing.rs"]
mod timing;

use burn::tensor::module::{conv_transpose3d, conv3d};
use burn::tensor::ops::{ConvOptions, ConvTransposeOptions};
use burn::tensor::{Device, Distribution, Tensor};
use deformnet::ops::conv::{self, TransposeGeometry};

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

fn main() {
    let allocator = timing::steady_state_allocator();
    let filter = std::env::args().nth(1).unwrap_or_default();
    println!("3D convolutions, batch 16, flex, {} threads, {allocator}", deformnet::backend::cpu_threads());
    println!("{:<52} {:>10} {:>10} {:>10}", "case", "median ms", "min ms", "samples");
    let device = Device::flex().autodiff();
    device.seed(0);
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
        let ours = |x: Tensor<5>| {
            if l.transposed {
                let g = TransposeGeometry { stride: [s; 3], padding: [p; 3], padding_out: [0; 3] };
                conv::conv_transpose3d(x, w.clone(), Some(b.clone()), g).expect("shapes")
            } else {
                conv::conv3d(x, w.clone(), Some(b.clone()), [s; 3], [p; 3]).expect("shapes")
            }
        };
        let only = std::env::var("CONV_TIMING_ONLY").unwrap_or_default();
        for (who, fwd) in [("burn", &burn_op as &dyn Fn(Tensor<5>) -> Tensor<5>), ("ours", &ours)] {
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
