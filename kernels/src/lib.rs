//! Host kernels of the `deformnet` crate on plain `f32` slices, in their own crate so that they are
//! compiled with optimizations (and auto-vectorized) under every profile: the main crate's dev
//! profile is at opt-level 1, where LLVM does not vectorize loops.
//!
//! [`conv3d`] is a direct 3D convolution (cross-correlation, groups 1, dilation 1) with its input
//! and weight gradients. Burn's layout (`[batch, channels, d, h, w]`, weights
//! `[out, in, kd, kh, kw]`) at the boundary; inside, channels-last with the padding materialized,
//! so that every kernel tap reads one contiguous row of channels and the innermost loop runs
//! over output (or input) channels with the weights in L1. No im2col matrix is built.

pub mod conv3d;
