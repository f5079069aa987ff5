//! Against burn's own `conv2d` / `conv3d` / `conv_transpose3d` (an independent implementation):
//! forward and the gradients of x, weight and bias, on flex (the project's kernels) for the
//! geometries DeformNet and the reference network use and a few odd ones.

use burn::tensor::module::{conv_transpose3d as burn_conv_transpose3d, conv2d as burn_conv2d, conv3d as burn_conv3d};
use burn::tensor::ops::{ConvOptions, ConvTransposeOptions};
use burn::tensor::{Device, Distribution, Tensor, TensorData};
use rand::{Rng, SeedableRng};

use super::*;

#[derive(Clone)]
struct Grads {
    out: Vec<f32>,
    x: Vec<f32>,
    w: Vec<f32>,
    b: Vec<f32>,
}

fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().convert::<f32>().try_to_vec::<f32>().expect("f32 data")
}

/// Forward and the gradients of `sum(out * g)` for a fixed random `g`.
fn run<const D: usize>(
    x: &Tensor<D>,
    w: &Tensor<D>,
    b: &Tensor<1>,
    seed: u64,
    op: impl Fn(Tensor<D>, Tensor<D>, Tensor<1>) -> Tensor<D>,
) -> Grads {
    let (x, w, b) = (x.clone().require_grad(), w.clone().require_grad(), b.clone().require_grad());
    let out = op(x.clone(), w.clone(), b.clone());
    // A local RNG: the backend's is global, and tests running beside this one draw from it.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let n = out.dims().iter().product::<usize>();
    let g = (0..n).map(|_| rng.random_range(-1.0f32..1.0)).collect::<Vec<_>>();
    let g = Tensor::<D>::from_data(TensorData::new(g, out.dims()), &out.device());
    let grads = (out.clone() * g).sum().backward();
    Grads {
        out: values(out),
        x: values(x.grad(&grads).expect("x grad")),
        w: values(w.grad(&grads).expect("w grad")),
        b: values(b.grad(&grads).expect("b grad")),
    }
}

fn assert_close(what: &str, got: &[f32], want: &[f32]) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    let scale = want.iter().fold(0.0f32, |m, v| m.max(v.abs())).max(1e-6);
    let worst = got.iter().zip(want).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    assert!(worst <= 1e-5 * scale.max(1.0) * 10.0, "{what}: worst difference {worst} (scale {scale})");
}

fn compare(ours: Grads, burns: Grads, case: &str) {
    assert_close(&format!("{case} output"), &ours.out, &burns.out);
    assert_close(&format!("{case} d/dx"), &ours.x, &burns.x);
    assert_close(&format!("{case} d/dweight"), &ours.w, &burns.w);
    assert_close(&format!("{case} d/dbias"), &ours.b, &burns.b);
}

const LAYOUTS: [Layout; 2] = [Layout::ChannelsFirst, Layout::ChannelsLast];

/// `op` on the channels-first `x` permuted to `layout`, its output permuted back (gradients
/// flow through both permutations).
fn in_layout(layout: Layout, x: Tensor<5>, op: impl FnOnce(Tensor<5>) -> Tensor<5>) -> Tensor<5> {
    match layout {
        Layout::ChannelsFirst => op(x),
        Layout::ChannelsLast => op(x.permute([0, 2, 3, 4, 1])).permute([0, 4, 1, 2, 3]),
    }
}

fn random<const D: usize>(dims: [usize; D], device: &Device) -> Tensor<D> {
    Tensor::random(dims, Distribution::Uniform(-1.0, 1.0), device)
}

#[test]
fn conv3d_matches_burn_forward_and_gradients() {
    let device = Device::flex().autodiff();
    device.seed(3);
    // (x dims, out channels, kernel, stride, padding)
    let cases: [([usize; 5], usize, [usize; 3], [usize; 3], [usize; 3]); 5] = [
        ([2, 3, 8, 8, 8], 4, [3; 3], [1; 3], [1; 3]),          // decoder k3 s1 p1
        ([2, 1, 8, 8, 8], 4, [3; 3], [2; 3], [1; 3]),          // encoder k3 s2 p1, one channel
        ([2, 3, 8, 8, 8], 3, [4; 3], [4; 3], [0; 3]),          // the FFD head, kernel = stride
        ([1, 2, 5, 6, 7], 3, [3, 2, 1], [1, 2, 3], [0, 1, 2]), // odd sizes, per-axis options
        ([3, 2, 4, 4, 4], 2, [5; 3], [1; 3], [2; 3]),          // kernel wider than half the volume
    ];
    for (dims, out_channels, kernel, stride, padding) in cases {
        let x = random(dims, &device);
        let w = random([out_channels, dims[1], kernel[0], kernel[1], kernel[2]], &device);
        let b = random([out_channels], &device);
        for layout in LAYOUTS {
            let ours = run(&x, &w, &b, 9, |x, w, b| {
                in_layout(layout, x, |x| conv3d(x, w, Some(b), stride, padding, layout).expect("valid shapes"))
            });
            let burns =
                run(&x, &w, &b, 9, |x, w, b| burn_conv3d(x, w, Some(b), ConvOptions::new(stride, padding, [1; 3], 1)));
            compare(ours, burns, &format!("conv3d {dims:?} k{kernel:?} s{stride:?} p{padding:?} {layout:?}"));
        }
    }
}

#[test]
fn conv2d_matches_burn_forward_and_gradients() {
    let device = Device::flex().autodiff();
    device.seed(7);
    // (x dims, out channels, kernel, stride, padding)
    let cases: [([usize; 4], usize, [usize; 2], [usize; 2], [usize; 2]); 4] = [
        ([2, 3, 16, 16], 8, [3; 2], [2; 2], [1; 2]), // the reference encoder, k3 s2 p1
        ([2, 3, 12, 12], 4, [5; 2], [2; 2], [2; 2]), // the Inception stem, k5 s2 p2
        ([3, 6, 5, 5], 4, [1; 2], [1; 2], [0; 2]),   // a 1x1 branch
        ([1, 2, 7, 9], 3, [3, 2], [1, 2], [1, 0]),   // odd sizes, per-axis options
    ];
    for (dims, out_channels, kernel, stride, padding) in cases {
        let x = random(dims, &device);
        let w = random([out_channels, dims[1], kernel[0], kernel[1]], &device);
        let b = random([out_channels], &device);
        let burns =
            run(&x, &w, &b, 8, |x, w, b| burn_conv2d(x, w, Some(b), ConvOptions::new(stride, padding, [1; 2], 1)));
        let ours = run(&x, &w, &b, 8, |x, w, b| {
            conv2d(x, w, Some(b), stride, padding, Layout::ChannelsFirst).expect("valid shapes")
        });
        compare(ours, burns.clone(), &format!("conv2d {dims:?} k{kernel:?} s{stride:?} p{padding:?}"));
        let last = run(&x, &w, &b, 8, |x, w, b| {
            let x = x.permute([0, 2, 3, 1]);
            conv2d(x, w, Some(b), stride, padding, Layout::ChannelsLast).expect("valid shapes").permute([0, 3, 1, 2])
        });
        compare(last, burns, &format!("conv2d {dims:?} k{kernel:?} s{stride:?} p{padding:?} channels last"));
    }
}

#[test]
fn conv_transpose3d_matches_burn_forward_and_gradients() {
    let device = Device::flex().autodiff();
    device.seed(4);
    // (x dims, out channels, kernel, stride, padding, padding_out)
    let cases: [([usize; 5], usize, [usize; 3], [usize; 3], [usize; 3], [usize; 3]); 4] = [
        ([2, 4, 4, 4, 4], 3, [4; 3], [2; 3], [1; 3], [0; 3]), // the U-Net's upsampling, k4 s2 p1
        ([1, 2, 3, 4, 5], 2, [3; 3], [2; 3], [1; 3], [1; 3]), // with an extra output row
        ([2, 3, 3, 3, 3], 2, [2, 3, 1], [1, 3, 2], [0, 1, 0], [0, 2, 1]),
        ([1, 1, 2, 2, 2], 1, [3; 3], [1; 3], [0; 3], [0; 3]),
    ];
    for (dims, out_channels, kernel, stride, padding, padding_out) in cases {
        let x = random(dims, &device);
        let w = random([dims[1], out_channels, kernel[0], kernel[1], kernel[2]], &device);
        let b = random([out_channels], &device);
        let geometry = TransposeGeometry { stride, padding, padding_out };
        let options = ConvTransposeOptions::new(stride, padding, padding_out, [1; 3], 1);
        for layout in LAYOUTS {
            let ours = run(&x, &w, &b, 5, |x, w, b| {
                in_layout(layout, x, |x| conv_transpose3d(x, w, Some(b), geometry, layout).expect("valid shapes"))
            });
            let burns = run(&x, &w, &b, 5, |x, w, b| burn_conv_transpose3d(x, w, Some(b), options.clone()));
            compare(ours, burns, &format!("conv_transpose3d {dims:?} {geometry:?} {layout:?}"));
        }
    }
}

/// The extension's other backends (burn's own ops behind it) and its autodiff glue there: one
/// convolution and one transposed convolution on ndarray, and on wgpu where an adapter exists.
#[test]
fn other_backends_match_burn_forward_and_gradients() {
    #[allow(deprecated)]
    let mut devices = vec![Device::ndarray().autodiff()];
    devices.extend(crate::backend::test_wgpu_device().map(|d| d.autodiff()));
    for device in devices {
        device.seed(6);
        let x = random([2, 3, 6, 6, 6], &device);
        let (w, b) = (random([4, 3, 3, 3, 3], &device), random([4], &device));
        let burns =
            run(&x, &w, &b, 2, |x, w, b| burn_conv3d(x, w, Some(b), ConvOptions::new([2; 3], [1; 3], [1; 3], 1)));
        let (wt, bt) = (random([3, 2, 4, 4, 4], &device), random([2], &device));
        let geometry = TransposeGeometry { stride: [2; 3], padding: [1; 3], padding_out: [0; 3] };
        let options = ConvTransposeOptions::new([2; 3], [1; 3], [0; 3], [1; 3], 1);
        let burns_t = run(&x, &wt, &bt, 3, |x, w, b| burn_conv_transpose3d(x, w, Some(b), options.clone()));
        for layout in LAYOUTS {
            let ours = run(&x, &w, &b, 2, |x, w, b| {
                in_layout(layout, x, |x| conv3d(x, w, Some(b), [2; 3], [1; 3], layout).expect("valid shapes"))
            });
            compare(ours, burns.clone(), &format!("conv3d on {device:?} {layout:?}"));
            let ours = run(&x, &wt, &bt, 3, |x, w, b| {
                in_layout(layout, x, |x| conv_transpose3d(x, w, Some(b), geometry, layout).expect("valid shapes"))
            });
            compare(ours, burns_t.clone(), &format!("conv_transpose3d on {device:?} {layout:?}"));
        }
    }
}

#[test]
fn modules_run_through_the_fast_path_with_their_own_options() {
    use burn::nn::PaddingConfig3d;
    use burn::nn::conv::{Conv3dConfig, ConvTranspose3dConfig};
    let device = Device::flex();
    device.seed(5);
    let x = random([2, 3, 6, 6, 6], &device);
    let conv = Conv3dConfig::new([3, 4], [3; 3])
        .with_stride([2; 3])
        .with_padding(PaddingConfig3d::Explicit(1, 1, 1))
        .init(&device);
    assert_close("Conv3d module", &values(conv.forward_fast(x.clone())), &values(conv.forward(x.clone())));
    let same = Conv3dConfig::new([3, 2], [3; 3]).with_padding(PaddingConfig3d::Same).init(&device);
    assert_close("Conv3d, same padding", &values(same.forward_fast(x.clone())), &values(same.forward(x.clone())));
    let up = ConvTranspose3dConfig::new([3, 2], [4; 3]).with_stride([2; 3]).with_padding([1; 3]).init(&device);
    assert_close("ConvTranspose3d module", &values(up.forward_fast(x.clone())), &values(up.forward(x.clone())));
    // Channels-last, through the kernels and through burn's fallback ("same" padding).
    let last = |m: &dyn Conv3dFast| values(m.forward_channels_last(x.clone().permute([0, 2, 3, 4, 1])));
    let first_to_last = |t: Tensor<5>| values(t.permute([0, 2, 3, 4, 1]));
    assert_close("Conv3d, channels last", &last(&conv), &first_to_last(conv.forward(x.clone())));
    assert_close("Conv3d, same, channels last", &last(&same), &first_to_last(same.forward(x.clone())));
    assert_close("ConvTranspose3d, channels last", &last(&up), &first_to_last(up.forward(x)));

    use burn::nn::PaddingConfig2d;
    use burn::nn::conv::Conv2dConfig;
    let image = random([2, 3, 9, 9], &device);
    for padding in [PaddingConfig2d::Explicit(1, 1, 1, 1), PaddingConfig2d::Explicit(0, 1, 2, 1), PaddingConfig2d::Same]
    {
        let conv = Conv2dConfig::new([3, 4], [3; 2]).with_padding(padding.clone()).init(&device);
        let (fast, plain) = (values(conv.forward_fast(image.clone())), values(conv.forward(image.clone())));
        assert_close(&format!("Conv2d, {padding:?}"), &fast, &plain);
        let last = values(conv.forward_channels_last(image.clone().permute([0, 2, 3, 1])));
        let plain_last = values(conv.forward(image.clone()).permute([0, 2, 3, 1]));
        assert_close(&format!("Conv2d, {padding:?}, channels last"), &last, &plain_last);
    }
    // Wide layers stay on burn's op (the same numbers either way, in either layout).
    let wide = Conv2dConfig::new([256, 256], [1; 2]).init(&device);
    let x = random([1, 256, 3, 3], &device);
    assert_close("Conv2d, 256 -> 256", &values(wide.forward_fast(x.clone())), &values(wide.forward(x.clone())));
    let last = values(wide.forward_channels_last(x.clone().permute([0, 2, 3, 1])));
    assert_close("Conv2d, 256 -> 256, last", &last, &values(wide.forward(x).permute([0, 2, 3, 1])));
}

#[test]
fn mismatched_shapes_are_errors_naming_what_was_expected() {
    let device = Device::flex();
    let x = Tensor::<5>::zeros([1, 3, 4, 4, 4], &device);
    let first = Layout::ChannelsFirst;
    let zeros = |dims: [usize; 5]| Tensor::<5>::zeros(dims, &device);
    let message = conv3d(x.clone(), zeros([2, 4, 3, 3, 3]), None, [1; 3], [1; 3], first).unwrap_err().to_string();
    assert!(message.contains("4 input channels") && message.contains("has 3"), "{message}");
    // Channels-last, the last dimension is the channels: 4 of them here.
    let message =
        conv3d(x.clone(), zeros([2, 3, 3, 3, 3]), None, [1; 3], [1; 3], Layout::ChannelsLast).unwrap_err().to_string();
    assert!(message.contains("3 input channels") && message.contains("ChannelsLast) has 4"), "{message}");
    let message = conv3d(x.clone(), zeros([2, 3, 7, 7, 7]), None, [1; 3], [1; 3], first).unwrap_err().to_string();
    assert!(message.contains("do not fit"), "{message}");
    let bias = Some(Tensor::zeros([3], &device));
    let message = conv3d(x.clone(), zeros([2, 3, 3, 3, 3]), bias, [1; 3], [0; 3], first).unwrap_err().to_string();
    assert!(message.contains("bias [3], expected [2]"), "{message}");
    let geometry = TransposeGeometry { stride: [2; 3], padding: [0; 3], padding_out: [2; 3] };
    let message = conv_transpose3d(x, zeros([3, 2, 2, 2, 2]), None, geometry, first).unwrap_err().to_string();
    assert!(message.contains("does not fit"), "{message}");
    let image = Tensor::<4>::zeros([1, 3, 4, 4], &device);
    let message =
        conv2d(image, Tensor::zeros([2, 5, 3, 3], &device), None, [1; 2], [1; 2], first).unwrap_err().to_string();
    assert!(message.starts_with("conv2d") && message.contains("5 input channels"), "{message}");
}

/// The same conv3d forward + backward on every backend, against a naive f64 convolution.
mod cross_backend {
    use crate::backend::{BackendKind, device, test_wgpu_device};
    use burn::tensor::Device;
    use burn::tensor::ops::ConvOptions;
    use burn::tensor::{Tensor, TensorData, module::conv3d};
    use rand::{Rng, SeedableRng};

    const C_IN: usize = 4;
    const C_OUT: usize = 3;
    const S: usize = 8;
    const K: usize = 3;

    struct Case {
        x: Vec<f32>,
        w: Vec<f32>,
        b: Vec<f32>,
        g: Vec<f32>,
    }

    fn case() -> Case {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut v = |n: usize| (0..n).map(|_| rng.random_range(-1.0f32..1.0)).collect::<Vec<_>>();
        Case { x: v(C_IN * S * S * S), w: v(C_OUT * C_IN * K * K * K), b: v(C_OUT), g: v(C_OUT * S * S * S) }
    }

    /// (output, d loss / d x, d loss / d w) with loss = sum(out * g).
    fn run(device: &Device, c: &Case) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
        let d = device.clone().autodiff();
        let x = Tensor::<5>::from_data(TensorData::new(c.x.clone(), [1, C_IN, S, S, S]), &d).require_grad();
        let w = Tensor::<5>::from_data(TensorData::new(c.w.clone(), [C_OUT, C_IN, K, K, K]), &d).require_grad();
        let b = Tensor::<1>::from_data(TensorData::new(c.b.clone(), [C_OUT]), &d);
        let g = Tensor::<5>::from_data(TensorData::new(c.g.clone(), [1, C_OUT, S, S, S]), &d);
        let out = conv3d(x.clone(), w.clone(), Some(b), ConvOptions::new([1; 3], [1; 3], [1; 3], 1));
        let loss = (out.clone() * g).sum();
        let grads = loss.backward();
        let v = |t: Tensor<5>| t.into_data().convert::<f32>().try_to_vec::<f32>().expect("f32 data");
        (v(out.inner()), v(x.grad(&grads).expect("x grad")), v(w.grad(&grads).expect("w grad")))
    }

    /// Naive zero-padded convolution in f64, and its gradient w.r.t. x.
    fn naive(c: &Case) -> (Vec<f64>, Vec<f64>) {
        let at = |ci: usize, z: isize, y: isize, x: isize| -> Option<usize> {
            let r = 0..S as isize;
            (r.contains(&z) && r.contains(&y) && r.contains(&x))
                .then(|| ((ci * S + z as usize) * S + y as usize) * S + x as usize)
        };
        let mut out = vec![0.0f64; C_OUT * S * S * S];
        let mut gx = vec![0.0f64; C_IN * S * S * S];
        for co in 0..C_OUT {
            for z in 0..S {
                for y in 0..S {
                    for x in 0..S {
                        let o = ((co * S + z) * S + y) * S + x;
                        let mut acc = c.b[co] as f64;
                        for ci in 0..C_IN {
                            for (kz, ky, kx) in
                                (0..K).flat_map(|a| (0..K).flat_map(move |b| (0..K).map(move |e| (a, b, e))))
                            {
                                let src = at(
                                    ci,
                                    z as isize + kz as isize - 1,
                                    y as isize + ky as isize - 1,
                                    x as isize + kx as isize - 1,
                                );
                                if let Some(i) = src {
                                    let wv = c.w[(((co * C_IN + ci) * K + kz) * K + ky) * K + kx] as f64;
                                    acc += wv * c.x[i] as f64;
                                    gx[i] += wv * c.g[o] as f64;
                                }
                            }
                        }
                        out[o] = acc;
                    }
                }
            }
        }
        (out, gx)
    }

    /// Largest |a - b| / max(1, |b|): absolute near zero, relative for large sums.
    fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
        assert_eq!(a.len(), b.len());
        a.iter().zip(b).map(|(x, y)| (x - y).abs() / y.abs().max(1.0)).fold(0.0, f32::max)
    }

    #[test]
    fn conv3d_forward_backward_agrees_on_every_backend() {
        let c = case();
        let (ref_out, ref_gx) = naive(&c);
        let ref_out: Vec<f32> = ref_out.iter().map(|&v| v as f32).collect();
        let ref_gx: Vec<f32> = ref_gx.iter().map(|&v| v as f32).collect();
        let mut devices = vec![("ndarray", device(BackendKind::NdArray, None).unwrap()), ("flex", Device::flex())];
        if let Some(w) = test_wgpu_device() {
            devices.push(("wgpu", w));
        }
        let mut results = Vec::new();
        for (name, d) in &devices {
            let (out, gx, gw) = run(d, &c);
            assert!(max_abs_diff(&out, &ref_out) < 1e-4, "{name}: forward differs from naive conv");
            assert!(max_abs_diff(&gx, &ref_gx) < 1e-4, "{name}: input gradient differs from naive");
            results.push((name, out, gx, gw));
        }
        let (_, o0, x0, w0) = &results[0];
        for (name, o, x, w) in &results[1..] {
            assert!(max_abs_diff(o, o0) < 1e-4, "{name} vs ndarray forward");
            assert!(max_abs_diff(x, x0) < 1e-4, "{name} vs ndarray d/dx");
            assert!(max_abs_diff(w, w0) < 1e-4, "{name} vs ndarray d/dw");
        }
    }
}
