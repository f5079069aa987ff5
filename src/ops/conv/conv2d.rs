use burn::tensor::Tensor;

use super::{Layout, conv3d};
use crate::{Error, Result};

/// 2D convolution (cross-correlation, groups 1, dilation 1), as `torch.nn.functional.conv2d`
/// and `burn::tensor::module::conv2d` compute it: [`conv3d`] on a volume of depth 1 with a
/// kernel of depth 1, so it runs on the same kernels and backward.
///
/// # Shapes
/// - x: `[batch, channels_in, h, w]`
/// - weight: `[channels_out, channels_in, kh, kw]`
/// - bias: `[channels_out]`
/// - output: `[batch, channels_out, (h + 2 p - kh) / s + 1, (w + 2 p - kw) / s + 1]`
///
/// # Errors
/// [`Error::Shape`] when the channels differ, a stride is zero or the kernel does not fit the
/// padded input.
pub fn conv2d(
    x: Tensor<4>,
    weight: Tensor<4>,
    bias: Option<Tensor<1>>,
    stride: [usize; 2],
    padding: [usize; 2],
) -> Result<Tensor<4>> {
    let [b, c, h, w] = x.dims();
    let [o, i, kh, kw] = weight.dims();
    let out = conv3d(
        x.reshape([b, c, 1, h, w]),
        weight.reshape([o, i, 1, kh, kw]),
        bias,
        [1, stride[0], stride[1]],
        [0, padding[0], padding[1]],
        Layout::ChannelsFirst,
    )
    .map_err(|e| match e {
        Error::Shape { message, .. } => Error::shape("conv2d", format!("{message} (as a volume of depth 1)")),
        e => e,
    })?;
    let [_, _, _, ho, wo] = out.dims();
    Ok(out.reshape([b, o, ho, wo]))
}
