//! 3D convolutions with the project's own backward, behind one call the model makes.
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

mod conv3d;
mod direct;
mod transpose3d;

pub use conv3d::conv3d;
pub use transpose3d::conv_transpose3d;

use burn::nn::PaddingConfig3d;
use burn::nn::conv::{Conv3d, ConvTranspose3d};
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
