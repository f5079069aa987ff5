//! Host kernels of the `deformnet` crate on plain `f32` slices and points, in their own crate so
//! that they are compiled with optimizations (and auto-vectorized) under every profile: the main
//! crate's dev profile is at opt-level 1, where LLVM does not vectorize loops.
//!
//! - [`conv`]: a direct 3D convolution (cross-correlation, groups 1, dilation 1) with its input
//!   and weight gradients. At the boundary burn's weight layout (`[out, in, kd, kh, kw]`) and
//!   volumes either channels-first (`[batch, channels, d, h, w]`, burn's) or channels-last
//!   (`[batch, d, h, w, channels]`, which a network keeping its activations that way passes
//!   without conversion); inside, channels-last with the padding materialized, so that every
//!   kernel tap reads one contiguous row of channels and the innermost loop runs over output
//!   (or input) channels. No im2col matrix is built. Each kernel keeps a block of voxels times
//!   two 8-lane chunks of channels in registers (up to 12 accumulators), so that FMAs do not
//!   wait on each other; where the CPU has AVX-512 the blocks take 16-lane registers (up to 16
//!   accumulators).
//! - [`assignment`]: the exact Earth Mover's assignment of two clouds of up to a few thousand
//!   points on their full cost matrix (auction, then Jonker-Volgenant, with SIMD row scans).
//!   The main crate's sparse solvers for larger clouds live beside its callers, in
//!   `deformnet::ops::emd`.
//! - [`activation`]: LeakyReLU's input gradient, vectorized under every profile.
//! - [`dispatch`]: which instruction set the kernels take. Runtime dispatch picks the widest
//!   the CPU has; `DEFORMNET_KERNELS=avx2` forces the 8-lane (AVX2 + FMA) kernels on an
//!   AVX-512 machine, so that one machine reports both paths (`auto` or unset: the widest; any
//!   other value is an error from [`dispatch::kernel_choice`]).
//! - [`peak`]: the machine's peak f32 FMA rate per instruction set, on one core or all.

#![warn(missing_docs)]

pub mod activation;
pub mod assignment;
pub mod conv;
pub mod dispatch;
pub mod peak;
