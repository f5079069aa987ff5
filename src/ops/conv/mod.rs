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
//! Volumes are channels-first (burn's `[batch, channels, d, h, w]`) or channels-last (`[batch,
//! d, h, w, channels]`, [`Layout`]). The kernels work channels-last, so a channels-first volume
//! is transposed on the way in and out of every convolution; the 3D networks keep their
//! activations channels-last ([`Conv3dFast::forward_channels_last`]) and pay for none of it.
//!
//! Same numbers as `burn::tensor::module::conv3d` / `conv_transpose3d` up to float summation
//! order (tests beside the code). The model calls [`Conv3dFast`] on burn's modules, so
//! checkpoints are unchanged. Groups and dilation other than 1 go to burn's op.

mod conv2d;
mod conv3d;
mod direct;
mod transpose3d;

pub use conv2d::conv2d;
pub use conv3d::conv3d;
pub use deformnet_kernels::conv::Layout;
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
    fn forward_fast(&self, input: Tensor<5>) -> Tensor<5> {
        self.forward_in(input, Layout::ChannelsFirst)
    }

    /// [`Conv3dFast::forward_fast`] on channels-last volumes: a network that keeps its
    /// activations channels-last skips the kernels' layout conversions (a transposing pass on
    /// each side of every convolution).
    ///
    /// # Shapes
    /// - input: `[batch, d, h, w, channels_in]`
    /// - output: `[batch, d_out, h_out, w_out, channels_out]`
    fn forward_channels_last(&self, input: Tensor<5>) -> Tensor<5> {
        self.forward_in(input, Layout::ChannelsLast)
    }

    /// The module's forward with input and output in `layout`.
    fn forward_in(&self, input: Tensor<5>, layout: Layout) -> Tensor<5>;
}

/// The permutation from channels-first `[b, c, d, h, w]` to channels-last `[b, d, h, w, c]`,
/// and back.
const TO_CHANNELS_LAST: [usize; 5] = [0, 2, 3, 4, 1];
const TO_CHANNELS_FIRST: [usize; 5] = [0, 4, 1, 2, 3];

/// A channels-first volume `[batch, channels, d, h, w]` as channels-last `[batch, d, h, w,
/// channels]` (a reshape for one channel, else a permutation that the first convolution
/// copies once).
pub fn channels_last(x: Tensor<5>) -> Tensor<5> {
    match x.dims() {
        [b, 1, d, h, w] => x.reshape([b, d, h, w, 1]),
        _ => x.permute(TO_CHANNELS_LAST),
    }
}

/// burn's own forward of a module, on an input in `layout` (permuted around it).
fn burn_forward(input: Tensor<5>, layout: Layout, forward: impl FnOnce(Tensor<5>) -> Tensor<5>) -> Tensor<5> {
    match layout {
        Layout::ChannelsFirst => forward(input),
        Layout::ChannelsLast => forward(input.permute(TO_CHANNELS_FIRST)).permute(TO_CHANNELS_LAST),
    }
}

impl Conv3dFast for Conv3d {
    fn forward_in(&self, input: Tensor<5>, layout: Layout) -> Tensor<5> {
        let padding = match self.padding {
            PaddingConfig3d::Valid => [0; 3],
            PaddingConfig3d::Explicit(d, h, w) => [d, h, w],
            // burn's own forward computes (and checks) "same" padding.
            PaddingConfig3d::Same => return burn_forward(input, layout, |x| self.forward(x)),
        };
        if self.groups != 1 || self.dilation != [1; 3] {
            return burn_forward(input, layout, |x| self.forward(x));
        }
        let bias = self.bias.as_ref().map(|b| b.val());
        // A shape burn's op would reject: let burn's forward say so.
        conv3d(input.clone(), self.weight.val(), bias, self.stride, padding, layout)
            .unwrap_or_else(|_| burn_forward(input, layout, |x| self.forward(x)))
    }
}

impl Conv3dFast for ConvTranspose3d {
    fn forward_in(&self, input: Tensor<5>, layout: Layout) -> Tensor<5> {
        if self.groups != 1 || self.dilation != [1; 3] {
            return burn_forward(input, layout, |x| self.forward(x));
        }
        let geometry = transpose3d::TransposeGeometry {
            stride: self.stride,
            padding: self.padding,
            padding_out: self.padding_out,
        };
        let bias = self.bias.as_ref().map(|b| b.val());
        conv_transpose3d(input.clone(), self.weight.val(), bias, geometry, layout)
            .unwrap_or_else(|_| burn_forward(input, layout, |x| self.forward(x)))
    }
}

pub use transpose3d::TransposeGeometry;

/// Above this many input x output channels a 2D layer stays on burn's op: flex's im2col + GEMM
/// forward then beats the direct kernel by more than the backward gains. Timed forward +
/// backward on flex at batch 16, the direct kernels win up to 128 -> 256 channels and lose at
/// 256 -> 256.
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
    fn forward_fast(&self, input: Tensor<4>) -> Tensor<4> {
        self.forward_in(input, Layout::ChannelsFirst)
    }

    /// [`Conv2dFast::forward_fast`] on channels-last images (no layout conversion around the
    /// kernels; burn's op, where it runs, is permuted around).
    ///
    /// # Shapes
    /// - input: `[batch, h, w, channels_in]`
    /// - output: `[batch, h_out, w_out, channels_out]`
    fn forward_channels_last(&self, input: Tensor<4>) -> Tensor<4> {
        self.forward_in(input, Layout::ChannelsLast)
    }

    /// The module's forward with input and output in `layout`.
    fn forward_in(&self, input: Tensor<4>, layout: Layout) -> Tensor<4>;
}

impl Conv2dFast for Conv2d {
    fn forward_in(&self, input: Tensor<4>, layout: Layout) -> Tensor<4> {
        let burn = |x: Tensor<4>| match layout {
            Layout::ChannelsFirst => self.forward(x),
            Layout::ChannelsLast => self.forward(x.permute([0, 3, 1, 2])).permute([0, 2, 3, 1]),
        };
        let padding = match self.padding {
            PaddingConfig2d::Valid => [0; 2],
            PaddingConfig2d::Explicit(top, left, bottom, right) if top == bottom && left == right => [top, left],
            _ => return burn(input),
        };
        let [out_channels, in_channels, _, _] = self.weight.dims();
        if self.groups != 1 || self.dilation != [1; 2] || in_channels * out_channels > DIRECT_2D_MAX_CHANNEL_PRODUCT {
            return burn(input);
        }
        let bias = self.bias.as_ref().map(|b| b.val());
        conv2d(input.clone(), self.weight.val(), bias, self.stride, padding, layout).unwrap_or_else(|_| burn(input))
    }
}

/// Dims in `layout` of a volume of channels-first dims `[b, c, d, h, w]`.
fn dims_in(layout: Layout, dims: [usize; 5]) -> [usize; 5] {
    match layout {
        Layout::ChannelsFirst => dims,
        Layout::ChannelsLast => TO_CHANNELS_LAST.map(|i| dims[i]),
    }
}

/// Channels-first dims `[b, c, d, h, w]` of a volume of dims `dims` in `layout`.
fn channels_first_dims(layout: Layout, dims: [usize; 5]) -> [usize; 5] {
    match layout {
        Layout::ChannelsFirst => dims,
        Layout::ChannelsLast => TO_CHANNELS_FIRST.map(|i| dims[i]),
    }
}

/// x's channels (in `layout`) against the weight's (`weight_dims` names the weight's dimensions
/// in the message).
fn check_channels(
    op: &'static str,
    layout: Layout,
    weight_dims: &str,
    x: [usize; 5],
    weight: [usize; 5],
    weight_channels: usize,
) -> crate::Result<()> {
    let channels = channels_first_dims(layout, x)[1];
    if weight_channels == channels {
        return Ok(());
    }
    Err(crate::Error::shape(
        op,
        format!(
            "weight {weight_dims} = {weight:?} expects {weight_channels} input channels, x {x:?} ({layout:?}) has {channels}"
        ),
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

/// `out + bias` over a volume in `layout`.
fn add_bias(out: Tensor<5>, bias: Option<Tensor<1>>, layout: Layout) -> Tensor<5> {
    match bias {
        Some(bias) => {
            let channels = bias.dims()[0];
            out + bias.reshape(dims_in(layout, [1, channels, 1, 1, 1]))
        }
        None => out,
    }
}

#[cfg(test)]
mod tests;
