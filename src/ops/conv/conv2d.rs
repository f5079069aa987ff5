use burn::tensor::Tensor;

use super::{Layout, conv3d};
use crate::{Error, Result};

/// 2D convolution (cross-correlation, groups 1, dilation 1), as `torch.nn.functional.conv2d`
/// and `burn::tensor::module::conv2d` compute it: [`conv3d`] on a volume of depth 1 with a
/// kernel of depth 1, so it runs on the same kernels and backward.
///
/// # Shapes
/// - x: `[batch, channels_in, h, w]` ([`Layout::ChannelsFirst`]) or `[batch, h, w,
///   channels_in]` ([`Layout::ChannelsLast`])
/// - weight: `[channels_out, channels_in, kh, kw]` (either layout)
/// - bias: `[channels_out]`
/// - output: `[batch, channels_out, (h + 2 p - kh) / s + 1, (w + 2 p - kw) / s + 1]`, or
///   channels-last the same sizes with the channels last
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
    layout: Layout,
) -> Result<Tensor<4>> {
    // A depth axis of size 1 just before h.
    let x = match (layout, x.dims()) {
        (Layout::ChannelsFirst, [b, c, h, w]) => x.reshape([b, c, 1, h, w]),
        (Layout::ChannelsLast, [b, h, w, c]) => x.reshape([b, 1, h, w, c]),
    };
    let [o, i, kh, kw] = weight.dims();
    let out = conv3d(
        x,
        weight.reshape([o, i, 1, kh, kw]),
        bias,
        [1, stride[0], stride[1]],
        [0, padding[0], padding[1]],
        layout,
    )
    .map_err(|e| match e {
        Error::Shape { message, .. } => Error::shape("conv2d", format!("{message} (as a volume of depth 1)")),
        e => e,
    })?;
    Ok(match (layout, out.dims()) {
        (Layout::ChannelsFirst, [b, o, _, ho, wo]) => out.reshape([b, o, ho, wo]),
        (Layout::ChannelsLast, [b, _, ho, wo, o]) => out.reshape([b, ho, wo, o]),
    })
}
