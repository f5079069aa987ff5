use burn::backend::Dispatch;
use burn::tensor::Tensor;

use super::direct::{Conv, DirectConv3dOps};
use super::{Layout, add_bias, channels_first_dims, check_bias, check_channels};
use crate::{Error, Result};

/// 3D convolution (cross-correlation, groups 1, dilation 1), as `torch.nn.functional.conv3d`
/// and `burn::tensor::module::conv3d` compute it:
/// `out[b, o, z] = bias[o] + sum_{c, k} weight[o, c, k] * x[b, c, z * stride + k - padding]`,
/// zero outside the volume.
///
/// On flex (f32) a direct kernel with its own backward (see the module docs); on the other
/// backends burn's op.
///
/// # Shapes
/// - x: `[batch, channels_in, d, h, w]` ([`Layout::ChannelsFirst`]) or `[batch, d, h, w,
///   channels_in]` ([`Layout::ChannelsLast`])
/// - weight: `[channels_out, channels_in, kd, kh, kw]` (burn's and PyTorch's, either layout)
/// - bias: `[channels_out]`
/// - output: `[batch, channels_out, (d + 2 p - kd) / s + 1, ...]`, or channels-last the same
///   sizes with the channels last
///
/// # Errors
/// [`Error::Shape`] when the channels differ, a stride is zero or the kernel does not fit the
/// padded input.
pub fn conv3d(
    x: Tensor<5>,
    weight: Tensor<5>,
    bias: Option<Tensor<1>>,
    stride: [usize; 3],
    padding: [usize; 3],
    layout: Layout,
) -> Result<Tensor<5>> {
    let x_dims = channels_first_dims(layout, x.dims());
    let [_, _, d, h, w] = x_dims;
    let [out_channels, weight_channels, kd, kh, kw] = weight.dims();
    check_channels("conv3d", layout, "[O, C, kd, kh, kw]", x.dims(), weight.dims(), weight_channels)?;
    check_bias("conv3d", bias.as_ref(), out_channels)?;
    for (i, (size, kernel)) in [(d, kd), (h, kh), (w, kw)].into_iter().enumerate() {
        if stride[i] == 0 || size == 0 || kernel == 0 || size + 2 * padding[i] < kernel {
            return Err(Error::shape(
                "conv3d",
                format!(
                    "kernel {:?}, stride {stride:?} and padding {padding:?} do not fit x {:?}",
                    [kd, kh, kw],
                    x.dims()
                ),
            ));
        }
    }
    let out = Tensor::<5>::from_dispatch(<Dispatch as DirectConv3dOps>::direct_conv3d(
        x.into_dispatch(),
        weight.into_dispatch(),
        Conv { stride, padding, layout },
    ));
    Ok(add_bias(out, bias, layout))
}
