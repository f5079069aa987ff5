//! Direct 3D convolution: forward, input gradient and weight gradient.
//!
//! `out[b, o, z] = sum_{c, k} w[o, c, k] * x[b, c, z * stride + k - padding]` (zero outside).
//!
//! The modules, in the order a call passes through them:
//! - `geometry`: [`Geometry`], the sizes of one convolution, and the row indices the kernels
//!   read (every output voxel's first tap, every tap's offset, the taps covering a voxel of x);
//! - `layout`: [`Layout`] and the conversion of volumes to padded rows of channels and back;
//! - `weights`: burn's weight in the kernels' per-tap matrices;
//! - `simd`: the 8-lane arrays the portable blocks accumulate in, and the AVX2 + FMA dispatch;
//! - `forward`: [`forward()`], blocks of output voxels times chunks of output channels (also the
//!   input gradient at stride 1, a convolution with the kernel flipped);
//! - `input_grad`: [`input_grad()`] and, for strides above 1, the gather of every voxel of x from
//!   the output voxels whose windows cover it;
//! - `weight_grad`: [`weight_grad()`], sums over tiles of output voxels per tap;
//! - `avx512`: the same blocks on 16-lane AVX-512 registers, taken where the CPU has them.

// The blocks index their fixed-size accumulator arrays and rows with counted loops over
// constants, which LLVM unrolls into registers; iterator chains would obscure which value
// meets which and change nothing in the sums.
#![allow(clippy::needless_range_loop)]

#[macro_use]
mod simd;

#[cfg(target_arch = "x86_64")]
mod avx512;
mod forward;
mod geometry;
mod input_grad;
mod layout;
mod weight_grad;
mod weights;

#[cfg(test)]
mod tests;

pub use forward::forward;
pub use geometry::Geometry;
pub use input_grad::input_grad;
pub use layout::Layout;
pub use weight_grad::weight_grad;
