//! The three kernels against naive sums of the convolution's terms.

use super::*;

fn values(n: usize, seed: u32) -> Vec<f32> {
    (0..n)
        .map(|i| ((i as u32).wrapping_mul(2_654_435_761).wrapping_add(seed) >> 8) as f32 / (1u32 << 24) as f32 - 0.5)
        .collect()
}

/// `f(b, o, c, out_voxel, x_voxel, tap)` for every term of the naive convolution sum.
fn naive_terms(g: &Geometry, mut f: impl FnMut(usize, usize, usize, usize, usize, usize)) {
    let out = g.output().unwrap();
    let [d, h, w] = g.input;
    let [kd, kh, kw] = g.kernel;
    for b in 0..g.batch {
        for (oz, oy, ox) in (0..out[0]).flat_map(|z| (0..out[1]).flat_map(move |y| (0..out[2]).map(move |x| (z, y, x))))
        {
            for (a, bb, cc) in (0..kd).flat_map(|a| (0..kh).flat_map(move |b| (0..kw).map(move |c| (a, b, c)))) {
                let iz = (oz * g.stride[0] + a) as isize - g.padding[0] as isize;
                let iy = (oy * g.stride[1] + bb) as isize - g.padding[1] as isize;
                let ix = (ox * g.stride[2] + cc) as isize - g.padding[2] as isize;
                if iz < 0 || iy < 0 || ix < 0 || iz >= d as isize || iy >= h as isize || ix >= w as isize {
                    continue;
                }
                let xv = ((iz as usize) * h + iy as usize) * w + ix as usize;
                let ov = (oz * out[1] + oy) * out[2] + ox;
                for o in 0..g.out_channels {
                    for c in 0..g.in_channels {
                        f(b, o, c, ov, xv, (a * kh + bb) * kw + cc);
                    }
                }
            }
        }
    }
}

fn close(a: &[f32], b: &[f32], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= 1e-4 * (1.0 + y.abs()), "{what}[{i}]: {x} vs naive {y}");
    }
}

#[cfg(target_arch = "x86_64")]
fn avx512_on() -> bool {
    avx512::available()
}

#[cfg(not(target_arch = "x86_64"))]
fn avx512_on() -> bool {
    false
}

/// The 8-lane path too on a CPU with AVX-512 (the only test of this crate that runs
/// convolutions, so turning the wide path off does not race another test).
#[test]
fn kernels_match_naive_sums() {
    kernels_match_naive_sums_on_this_path();
    #[cfg(target_arch = "x86_64")]
    if avx512::available() {
        avx512::allow(false);
        kernels_match_naive_sums_on_this_path();
        avx512::allow(true);
    }
}

/// The three kernels against the naive sums, for strides 1 to 4, channel counts that leave
/// partial SIMD chunks or an odd number of them, and more voxels than one block.
fn kernels_match_naive_sums_on_this_path() {
    let geometries = [
        (2, 3, 5, [5, 6, 7], [3, 3, 3], [1, 1, 1], [1, 1, 1]),
        (1, 16, 19, [4, 5, 6], [3, 3, 3], [1, 1, 1], [1, 1, 1]),
        (2, 9, 33, [6, 6, 6], [4, 4, 4], [2, 2, 2], [1, 1, 1]),
        (1, 1, 16, [7, 6, 5], [3, 2, 3], [1, 2, 1], [0, 1, 1]),
        (2, 32, 8, [4, 4, 4], [4, 4, 4], [4, 4, 4], [0, 0, 0]),
        // Strided input gradients wide enough for blocks of voxels along w.
        (1, 24, 5, [3, 5, 16], [4, 4, 4], [2, 2, 2], [1, 1, 1]),
        (2, 8, 16, [4, 4, 13], [3, 3, 3], [1, 1, 2], [1, 1, 1]),
        (1, 16, 32, [2, 3, 20], [3, 3, 4], [2, 1, 3], [1, 0, 1]),
    ];
    for (batch, c, o, input, kernel, stride, padding) in geometries {
        let g = Geometry { batch, in_channels: c, out_channels: o, input, kernel, stride, padding };
        let (nx, nw, ng) = g.lengths().unwrap();
        let (x, w, grad) = (values(nx, 1), values(nw, 2), values(ng, 3));
        let (vin, vout, taps) = (input.iter().product::<usize>(), ng / (batch * o), g.taps());
        let (mut out, mut gx, mut gw) = (vec![0.0f32; ng], vec![0.0f32; nx], vec![0.0f32; nw]);
        naive_terms(&g, |b, oc, ic, ov, xv, k| {
            let (oi, xi, wi) = ((b * o + oc) * vout + ov, (b * c + ic) * vin + xv, (oc * c + ic) * taps + k);
            out[oi] += w[wi] * x[xi];
            gx[xi] += w[wi] * grad[oi];
            gw[wi] += x[xi] * grad[oi];
        });
        let what = format!("{g:?}, AVX-512 {}", avx512_on());
        let first = Layout::ChannelsFirst;
        close(&forward(&g, first, &x, &w), &out, &format!("forward {what}"));
        close(&input_grad(&g, first, &w, &grad), &gx, &format!("input_grad {what}"));
        close(&weight_grad(&g, first, &x, &grad), &gw, &format!("weight_grad {what}"));
        // The same sums with x, the output and their gradients channels-last.
        let last = Layout::ChannelsLast;
        let (xl, gl) = (channels_last(&x, batch, c), channels_last(&grad, batch, o));
        close(&forward(&g, last, &xl, &w), &channels_last(&out, batch, o), &format!("forward, last {what}"));
        close(&input_grad(&g, last, &w, &gl), &channels_last(&gx, batch, c), &format!("input_grad, last {what}"));
        close(&weight_grad(&g, last, &xl, &gl), &gw, &format!("weight_grad, last {what}"));
    }
}

/// `[batch, channels, voxels...]` as `[batch, voxels..., channels]`.
fn channels_last(v: &[f32], batch: usize, channels: usize) -> Vec<f32> {
    let voxels = v.len() / (batch * channels);
    let mut out = vec![0.0; v.len()];
    for b in 0..batch {
        for c in 0..channels {
            for i in 0..voxels {
                out[(b * voxels + i) * channels + c] = v[(b * channels + c) * voxels + i];
            }
        }
    }
    out
}
