//! The strided input gradient's blocks on 16-lane registers.

use std::arch::x86_64::*;

use super::super::input_grad::{Gather, GatherRun, Pairs, input_grad_block, input_grad_slab_with};
use super::super::simd::LANES;
use super::{WIDE, wide};

/// `N` x voxels `stride` apart times `CH` registers of input channels from `chunk`: the 8-lane
/// `input_grad_block` on 16-lane registers.
#[inline(always)]
unsafe fn gather_block<const N: usize, const CH: usize>(
    p: &Gather<'_>,
    [zpairs, ypairs, xpairs]: Pairs<'_>,
    chunk: usize,
) -> [[__m512; CH]; N] {
    let Gather { grad, wt, g, c_pad, .. } = *p;
    let o = g.out_channels;
    let [_, oh, ow] = g.output().expect("valid geometry");
    let [_, kh, kw] = g.kernel;
    // SAFETY (the intrinsics): the caller runs with AVX-512F; `wide` returns 16 in-bounds values.
    unsafe {
        let mut acc = [[_mm512_setzero_ps(); CH]; N];
        for &(a, oz) in zpairs {
            for &(b, oy) in ypairs {
                for &(c, ox) in xpairs {
                    let k = (a * kh + b) * kw + c;
                    let gs = &grad[((oz * oh + oy) * ow + ox) * o..][..N * o];
                    let wk = &wt[k * o * c_pad..][..o * c_pad];
                    for oc in 0..o {
                        let w: [__m512; CH] =
                            std::array::from_fn(|h| _mm512_loadu_ps(wide(wk, oc * c_pad + chunk + h * WIDE).as_ptr()));
                        for v in 0..N {
                            let gv = _mm512_set1_ps(gs[v * o + oc]);
                            for h in 0..CH {
                                acc[v][h] = _mm512_fmadd_ps(gv, w[h], acc[v][h]);
                            }
                        }
                    }
                }
            }
        }
        acc
    }
}

/// The strided input gradient's blocks on 16-lane registers: channels 32 at a time, then 16,
/// and a last 8 on the 8-lane blocks.
struct Wide;

impl GatherRun for Wide {
    #[inline(always)]
    unsafe fn run<const N: usize>(gx: &mut [f32], p: &Gather<'_>, pairs: Pairs<'_>, (x0, y): (usize, usize)) {
        let (w, s, c_pad) = (p.g.input[2], p.g.stride[2], p.c_pad);
        let at = |v: usize, chunk: usize| (y * w + x0 + v * s) * c_pad + chunk;
        let mut chunk = 0;
        // SAFETY: the caller runs with AVX-512F; every store is 16 (or 8) values in bounds.
        unsafe {
            while chunk < c_pad {
                if chunk + 2 * WIDE <= c_pad {
                    for (v, acc) in gather_block::<N, 2>(p, pairs, chunk).iter().enumerate() {
                        for (h, acc) in acc.iter().enumerate() {
                            _mm512_storeu_ps(gx[at(v, chunk + h * WIDE)..][..WIDE].as_mut_ptr(), *acc);
                        }
                    }
                    chunk += 2 * WIDE;
                } else if chunk + WIDE <= c_pad {
                    for (v, [acc]) in gather_block::<N, 1>(p, pairs, chunk).iter().enumerate() {
                        _mm512_storeu_ps(gx[at(v, chunk)..][..WIDE].as_mut_ptr(), *acc);
                    }
                    chunk += WIDE;
                } else {
                    for (v, [acc]) in input_grad_block::<N, 1>(p, pairs, chunk).iter().enumerate() {
                        gx[at(v, chunk)..][..LANES].copy_from_slice(acc);
                    }
                    chunk += LANES;
                }
            }
        }
    }
}

/// One slab of the strided input gradient on 16-lane registers.
///
/// # Safety
/// The CPU must have AVX-512F ([`super::available`]).
#[target_feature(enable = "avx512f,avx2,fma")]
pub(in super::super) unsafe fn input_grad_slab(gx: &mut [f32], z: usize, p: &Gather<'_>) {
    // SAFETY: this function runs with AVX-512F.
    unsafe { input_grad_slab_with::<Wide>(gx, z, p) }
}
