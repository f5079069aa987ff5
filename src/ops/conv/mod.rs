//! 3D (and 2D, as depth-1 volumes) convolutions with the project's own backward, behind one
//! call the model makes.
//!
//! burn-flex 0.22 computes a 3D convolution's forward by tiled im2col + GEMM, but its backward
//! falls back to burn-backend's generic formulas: the weight gradient as a convolution of the
//! input with the output gradient as a (dilated) kernel and the input gradient as a transposed
//! convolution, 2-4x the forward on the small-channel volumes DeformNet uses. Here the three
//! primitives (forward, input gradient, weight gradient) are a backend extension (`direct`):
//! on flex (f32) direct kernels from `deformnet-kernels` (channels-last, no im2col matrix,
//! vectorized over channels), on ndarray and wgpu burn's own ops, and under autodiff a backward
//! made of the other two primitives. A transposed convolution is the input gradient of a
//! convolution, so it runs on the same three kernels.
//!
//! Same numbers as `burn::tensor::module::conv3d` / `conv_transpose3d` up to float summation
//! order (tests beside the code). The model calls [`Conv3dFast::forward_fast`] on burn's
//! modules, so checkpoints are unchanged. Groups and dilation other than 1 go to burn's op.

mod conv2d;
mod conv3d;
mod direct;
mod transpose3d;

pub use conv2d::conv2d;
pub use conv3d::conv3d;
pub use transpose3d::conv_transpose3d;

use burn::nn::conv::{Conv2d, Conv3d, ConvTranspose3d};
use burn::nn::{PaddingConfig2d, PaddingConfig3d};
use burn::tensor::Tensor;

/// Runs burn's `Conv3d` / `ConvTranspose3d` modules through this module's kernels (same
/// parameters, so checkpoints are unchanged).
pub trait Conv3dFast {
    /// The module's forward, computed by [`conv3d`] / [`conv_transpose3d`] when the module's
    /// options allow (groups 1, dilation 1, explicit or valid padding), else by burn.
    ///
    /// # Shapes
    /// - input: `[batch, channels_in, d, h, w]`
    /// - output: `[batch, channels_out, d_out, h_out, w_out]`
    fn forward_fast(&self, input: Tensor<5>) -> Tensor<5>;
}

impl Conv3dFast for Conv3d {
    fn forward_fast(&self, input: Tensor<5>) -> Tensor<5> {
        let padding = match self.padding {
            PaddingConfig3d::Valid => [0; 3],
            PaddingConfig3d::Explicit(d, h, w) => [d, h, w],
            // burn's own forward computes (and checks) "same" padding.
            PaddingConfig3d::Same => return self.forward(input),
        };
        if self.groups != 1 || self.dilation != [1; 3] {
            return self.forward(input);
        }
        let bias = self.bias.as_ref().map(|b| b.val());
        // A shape burn's op would reject: let burn's forward say so.
        conv3d(input.clone(), self.weight.val(), bias, self.stride, padding).unwrap_or_else(|_| self.forward(input))
    }
}

impl Conv3dFast for ConvTranspose3d {
    fn forward_fast(&self, input: Tensor<5>) -> Tensor<5> {
        if self.groups != 1 || self.dilation != [1; 3] {
            return self.forward(input);
        }
        let geometry = transpose3d::TransposeGeometry {
            stride: self.stride,
            padding: self.padding,
            padding_out: self.padding_out,
        };
        let bias = self.bias.as_ref().map(|b| b.val());
        conv_transpose3d(input.clone(), self.weight.val(), bias, geometry).unwrap_or_else(|_| self.forward(input))
    }
}

pub use transpose3d::TransposeGeometry;

/// Above this many input x output channels a 2D layer stays on burn's op: flex's im2col + GEMM
/// forward then beats the direct kernel by more than the backward gains. Measured on flex, batch
/// 16, forward + backward, direct / burn, after the kernels' register blocking (sixth session):
/// 3 -> 32 at 128^2 0.51, 32 -> 64 at 64^2 0.32, 64 -> 128 at 32^2 0.44, 128 -> 256 at 16^2
/// 0.70, 256 -> 256 at 8^2 1.18, Inception 1x1 64 -> 16 and 3x3 16 -> 24 at 16^2 0.23 and 0.27
/// (`examples/conv_timing.rs`).
pub const DIRECT_2D_MAX_CHANNEL_PRODUCT: usize = 128 * 256;

/// Runs burn's `Conv2d` module through [`conv2d`] (the same kernels as the 3D convolutions).
pub trait Conv2dFast {
    /// The module's forward, computed by [`conv2d`] when the module's options allow (groups 1,
    /// dilation 1, symmetric explicit or valid padding) and its channels are few enough
    /// ([`DIRECT_2D_MAX_CHANNEL_PRODUCT`]), else by burn.
    ///
    /// # Shapes
    /// - input: `[batch, channels_in, h, w]`
    /// - output: `[batch, channels_out, h_out, w_out]`
    fn forward_fast(&self, input: Tensor<4>) -> Tensor<4>;
}

impl Conv2dFast for Conv2d {
    fn forward_fast(&self, input: Tensor<4>) -> Tensor<4> {
        let padding = match self.padding {
            PaddingConfig2d::Valid => [0; 2],
            PaddingConfig2d::Explicit(top, left, bottom, right) if top == bottom && left == right => [top, left],
            _ => return self.forward(input),
        };
        let [out_channels, in_channels, _, _] = self.weight.dims();
        if self.groups != 1 || self.dilation != [1; 2] || in_channels * out_channels > DIRECT_2D_MAX_CHANNEL_PRODUCT {
            return self.forward(input);
        }
        let bias = self.bias.as_ref().map(|b| b.val());
        conv2d(input.clone(), self.weight.val(), bias, self.stride, padding).unwrap_or_else(|_| self.forward(input))
    }
}

/// x's channels against the weight's (`layout` names the weight's dimensions in the message).
fn check_channels(
    op: &'static str,
    layout: &str,
    x: [usize; 5],
    weight: [usize; 5],
    weight_channels: usize,
) -> crate::Result<()> {
    if weight_channels == x[1] {
        return Ok(());
    }
    Err(crate::Error::shape(
        op,
        format!("weight {layout} = {weight:?} expects {weight_channels} input channels, x {x:?} has {}", x[1]),
    ))
}

fn check_bias(op: &'static str, bias: Option<&Tensor<1>>, out_channels: usize) -> crate::Result<()> {
    match bias {
        Some(bias) if bias.dims() != [out_channels] => {
            Err(crate::Error::shape(op, format!("bias {:?}, expected [{out_channels}]", bias.dims())))
        }
        _ => Ok(()),
    }
}

/// `out + bias` over `[batch, channels, d, h, w]`.
fn add_bias(out: Tensor<5>, bias: Option<Tensor<1>>) -> Tensor<5> {
    match bias {
        Some(bias) => {
            let channels = bias.dims()[0];
            out + bias.reshape([1, channels, 1, 1, 1])
        }
        None => out,
    }
}

#[cfg(test)]
mod tests;
