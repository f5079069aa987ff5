use burn::backend::Dispatch;
use burn::tensor::Tensor;

use super::direct::{Conv, DirectConv3dOps};
use super::{Layout, add_bias, channels_first_dims, check_bias, check_channels, dims_in};
use crate::{Error, Result};

/// Stride, padding and extra output size of a transposed 3D convolution, per axis (z, y, x).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TransposeGeometry {
    /// Step in the output between neighbouring input cells, per axis.
    pub stride: [usize; 3],
    /// Cropped from both sides of the full output.
    pub padding: [usize; 3],
    /// Added to one side of the output, as burn's `padding_out` and PyTorch's `output_padding`.
    pub padding_out: [usize; 3],
}

/// Transposed 3D convolution (groups 1, dilation 1), as `torch.nn.functional.conv_transpose3d`
/// and `burn::tensor::module::conv_transpose3d` compute it:
/// `out[b, o, i * stride + k - padding] += weight[c, o, k] * x[b, c, i]`, plus `bias[o]`.
///
/// It is the input gradient of the convolution that maps the output back to x, so it runs on
/// the same kernels as [`conv3d`](super::conv3d) (see the module docs).
///
/// # Shapes
/// - x: `[batch, channels_in, d, h, w]` ([`Layout::ChannelsFirst`]) or `[batch, d, h, w,
///   channels_in]` ([`Layout::ChannelsLast`])
/// - weight: `[channels_in, channels_out, kd, kh, kw]` (burn's and PyTorch's, either layout)
/// - bias: `[channels_out]`
/// - output: `[batch, channels_out, (d - 1) * s - 2 p + kd + padding_out, ...]`, or
///   channels-last the same sizes with the channels last
///
/// # Errors
/// [`Error::Shape`] when the channels differ, a stride is zero, `padding_out` is not below the
/// stride or the padding crops the whole output.
pub fn conv_transpose3d(
    x: Tensor<5>,
    weight: Tensor<5>,
    bias: Option<Tensor<1>>,
    geometry: TransposeGeometry,
    layout: Layout,
) -> Result<Tensor<5>> {
    let [batch, _, d, h, w] = channels_first_dims(layout, x.dims());
    let [weight_channels, out_channels, kd, kh, kw] = weight.dims();
    check_channels("conv_transpose3d", layout, "[C, O, kd, kh, kw]", x.dims(), weight.dims(), weight_channels)?;
    check_bias("conv_transpose3d", bias.as_ref(), out_channels)?;
    let TransposeGeometry { stride, padding, padding_out } = geometry;
    let mut out_size = [0; 3];
    for (i, (size, kernel)) in [(d, kd), (h, kh), (w, kw)].into_iter().enumerate() {
        let full = size.saturating_sub(1) * stride[i] + kernel + padding_out[i];
        if stride[i] == 0 || size == 0 || padding_out[i] >= stride[i] || full <= 2 * padding[i] {
            return Err(Error::shape(
                "conv_transpose3d",
                format!("{geometry:?} does not fit x {:?} with kernel {:?}", x.dims(), [kd, kh, kw]),
            ));
        }
        out_size[i] = full - 2 * padding[i];
    }
    // The convolution A with weight [C, O, k] read as [out = C, in = O, k] maps the output
    // (out_size, O channels) to x's size: this is Aᵀ x.
    let output = dims_in(layout, [batch, out_channels, out_size[0], out_size[1], out_size[2]]);
    let out = <Dispatch as DirectConv3dOps>::direct_conv3d_input_grad(
        weight.into_dispatch(),
        x.into_dispatch(),
        output,
        Conv { stride, padding, layout },
    );
    let out = Tensor::<5>::from_dispatch(out);
    Ok(add_bias(out, bias, layout))
}
