//! The portable blocks' registers: arrays of [`LANES`] `f32`, which LLVM keeps in AVX2 registers
//! (or NEON pairs), and the dispatch that compiles a kernel for AVX2 + FMA where the CPU has
//! them.

/// SIMD width the kernels are blocked for: 8 f32 lanes (one AVX2 register); channel counts are
/// padded to a multiple of it inside.
pub(super) const LANES: usize = 8;

/// One register's worth of channels.
pub(super) type Lanes = [f32; LANES];

/// `LANES` values of `s` from `at`.
#[inline(always)]
pub(super) fn lanes(s: &[f32], at: usize) -> &Lanes {
    s[at..at + LANES].try_into().expect("LANES values")
}

/// `n` rounded up to whole chunks of [`LANES`].
#[inline(always)]
pub(super) fn padded_to_lanes(n: usize) -> usize {
    n.div_ceil(LANES) * LANES
}

/// `acc += a * b`, fused: one `vfmadd` per 8 lanes under AVX2 + FMA, native on aarch64 (a CPU
/// without FMA takes the slow but exact software path).
#[inline(always)]
pub(super) fn fma(acc: &mut Lanes, a: f32, b: &Lanes) {
    for j in 0..LANES {
        acc[j] = a.mul_add(b[j], acc[j]);
    }
}

/// Runs `$body` compiled for AVX2 + FMA where the CPU has them, else for the baseline target.
macro_rules! multiversion {
    ($vis:vis fn $name:ident($($arg:ident: $ty:ty),*) $body:block) => {
        $vis fn $name($($arg: $ty),*) {
            #[inline(always)]
            fn body($($arg: $ty),*) $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2,fma")]
                unsafe fn avx2($($arg: $ty),*) {
                    body($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                    // SAFETY: the CPU supports the features `avx2` was compiled for.
                    return unsafe { avx2($($arg),*) };
                }
            }
            body($($arg),*)
        }
    };
}
