//! The three primitives of a 3D convolution as a burn backend extension, so that the backward is
//! the project's own: on flex (f32) the direct kernels of `deformnet-kernels`; on ndarray and
//! wgpu burn's own ops (the same numbers, at burn's speed); under autodiff a backward that calls
//! the other two primitives.
//!
//! With `A` the convolution `x -> conv3d(x, w)` (stride s, padding p, no bias):
//! - [`DirectConv3dOps::direct_conv3d`]: `A x`
//! - [`DirectConv3dOps::direct_conv3d_input_grad`]: `Aᵀ g`, the input gradient, which is also the
//!   transposed convolution of `g` with `w`
//! - [`DirectConv3dOps::direct_conv3d_weight_grad`]: `d <A x, g> / d w`

// burn-ndarray is deprecated upstream; the project keeps it for numeric checks (the macro names it too).
#![allow(deprecated)]

use burn::backend::NdArray;
use burn::backend::autodiff::Autodiff;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::tensor::FloatTensor;
use burn::backend::{Backend, Cube, Flex, TensorMetadata, backend_extension};
use burn::tensor::TensorData;
use burn::tensor::ops::{ConvOptions, ConvTransposeOptions};
use deformnet_kernels::conv::{self as kernel, Geometry};

use super::{Layout, TO_CHANNELS_FIRST, TO_CHANNELS_LAST, channels_first_dims as dims_first, dims_in};

use crate::ops::flex_slices::{contiguous_f32, values};

/// See the module docs. Shapes: weight `[o, c, kd, kh, kw]`; x `[b, c, d, h, w]` and the
/// output (and `grad`) `[b, o, do, ho, wo]` in [`Layout::ChannelsFirst`], `[b, d, h, w, c]` and
/// `[b, do, ho, wo, o]` in [`Layout::ChannelsLast`].
#[backend_extension(Flex, NdArray, Cube, Autodiff)]
pub trait DirectConv3dOps: Backend {
    /// `A x`.
    fn direct_conv3d(x: FloatTensor<Self>, weight: FloatTensor<Self>, conv: Conv) -> FloatTensor<Self>;
    /// `Aᵀ grad`, of shape `input` (the x that `A` takes, in `conv.layout`).
    fn direct_conv3d_input_grad(
        weight: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        input: [usize; 5],
        conv: Conv,
    ) -> FloatTensor<Self>;
    /// `d <A x, grad> / d weight`, of shape `[o, c, kernel...]`.
    fn direct_conv3d_weight_grad(
        x: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        kernel: [usize; 3],
        conv: Conv,
    ) -> FloatTensor<Self>;
}

/// A convolution's stride and padding (per axis z, y, x) and the layout of its volumes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Conv {
    /// Step of the kernel per axis (z, y, x).
    pub stride: [usize; 3],
    /// Zero padding on both sides per axis (z, y, x).
    pub padding: [usize; 3],
    /// Layout of the input, gradient and output volumes.
    pub layout: Layout,
}

fn options(stride: [usize; 3], padding: [usize; 3]) -> ConvOptions<3> {
    ConvOptions::new(stride, padding, [1; 3], 1)
}

/// burn's own ops, for the backends without a kernel here (and flex's other dtypes); a
/// channels-last volume is permuted to channels-first around them.
mod burn_ops {
    use super::*;

    fn first<B: Backend>(x: FloatTensor<B>, layout: Layout) -> FloatTensor<B> {
        match layout {
            Layout::ChannelsFirst => x,
            Layout::ChannelsLast => B::float_permute(x, &TO_CHANNELS_FIRST),
        }
    }

    fn back<B: Backend>(x: FloatTensor<B>, layout: Layout) -> FloatTensor<B> {
        match layout {
            Layout::ChannelsFirst => x,
            Layout::ChannelsLast => B::float_permute(x, &TO_CHANNELS_LAST),
        }
    }

    pub fn conv3d<B: Backend>(x: FloatTensor<B>, weight: FloatTensor<B>, conv: Conv) -> FloatTensor<B> {
        back::<B>(B::conv3d(first::<B>(x, conv.layout), weight, None, options(conv.stride, conv.padding)), conv.layout)
    }

    pub fn input_grad<B: Backend>(
        weight: FloatTensor<B>,
        grad: FloatTensor<B>,
        input: [usize; 5],
        conv: Conv,
    ) -> FloatTensor<B> {
        let Conv { stride, padding, layout } = conv;
        let (grad, input) = (first::<B>(grad, layout), dims_first(layout, input));
        let [_, _, kd, kh, kw] = weight.shape().dims();
        let out = grad.shape().dims::<5>();
        let kernel = [kd, kh, kw];
        // The transposed convolution's size is (out - 1) s - 2 p + k; the rows a stride skipped
        // at the end of x come back as padding_out.
        let padding_out = [0, 1, 2].map(|i| input[i + 2] + 2 * padding[i] - ((out[i + 2] - 1) * stride[i] + kernel[i]));
        let options = ConvTransposeOptions::new(stride, padding, padding_out, [1; 3], 1);
        back::<B>(B::conv_transpose3d(grad, weight, None, options), layout)
    }

    pub fn weight_grad<B: Backend>(
        x: FloatTensor<B>,
        grad: FloatTensor<B>,
        kernel: [usize; 3],
        conv: Conv,
    ) -> FloatTensor<B> {
        let (x, grad) = (first::<B>(x, conv.layout), first::<B>(grad, conv.layout));
        let [_, c, ..] = x.shape().dims::<5>();
        let [_, o, ..] = grad.shape().dims::<5>();
        let weight = B::float_zeros([o, c, kernel[0], kernel[1], kernel[2]].into(), &x.device(), x.dtype().into());
        B::conv3d_weight_backward(x, weight, grad, options(conv.stride, conv.padding))
    }
}

/// The backends without a kernel here run burn's own ops.
macro_rules! burn_ops_backend {
    ($($backend:ty),*) => {$(
        impl DirectConv3dOps for $backend {
            fn direct_conv3d(x: FloatTensor<Self>, weight: FloatTensor<Self>, conv: Conv) -> FloatTensor<Self> {
                burn_ops::conv3d::<Self>(x, weight, conv)
            }
            fn direct_conv3d_input_grad(
                weight: FloatTensor<Self>,
                grad: FloatTensor<Self>,
                input: [usize; 5],
                conv: Conv,
            ) -> FloatTensor<Self> {
                burn_ops::input_grad::<Self>(weight, grad, input, conv)
            }
            fn direct_conv3d_weight_grad(
                x: FloatTensor<Self>,
                grad: FloatTensor<Self>,
                kernel: [usize; 3],
                conv: Conv,
            ) -> FloatTensor<Self> {
                burn_ops::weight_grad::<Self>(x, grad, kernel, conv)
            }
        }
    )*};
}

burn_ops_backend!(NdArray, Cube);

fn flex(values: Vec<f32>, shape: [usize; 5]) -> FlexTensor {
    FlexTensor::from_data(TensorData::new(values, shape))
}

fn dims5(t: &FlexTensor) -> [usize; 5] {
    t.shape().dims::<5>()
}

/// The kernels' geometry of the convolution of an x of (channels-first) dims `x` with a
/// weight of dims `weight`.
fn geometry(x: [usize; 5], weight: [usize; 5], conv: Conv) -> Geometry {
    let ([batch, in_channels, d, h, w], [out_channels, _, kd, kh, kw]) = (x, weight);
    let Conv { stride, padding, .. } = conv;
    Geometry { batch, in_channels, out_channels, input: [d, h, w], kernel: [kd, kh, kw], stride, padding }
}

impl DirectConv3dOps for Flex {
    fn direct_conv3d(x: FloatTensor<Self>, weight: FloatTensor<Self>, conv: Conv) -> FloatTensor<Self> {
        let g = geometry(dims_first(conv.layout, dims5(&x)), dims5(&weight), conv);
        match (contiguous_f32(&x), contiguous_f32(&weight), g.output()) {
            (Some(xv), Some(wv), Some([od, oh, ow])) => {
                let out = dims_in(conv.layout, [g.batch, g.out_channels, od, oh, ow]);
                flex(kernel::forward(&g, conv.layout, values(&xv), values(&wv)), out)
            }
            _ => burn_ops::conv3d::<Self>(x, weight, conv),
        }
    }

    fn direct_conv3d_input_grad(
        weight: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        input: [usize; 5],
        conv: Conv,
    ) -> FloatTensor<Self> {
        let g = geometry(dims_first(conv.layout, input), dims5(&weight), conv);
        match (contiguous_f32(&weight), contiguous_f32(&grad)) {
            (Some(wv), Some(gv)) if g.output().is_some() => {
                flex(kernel::input_grad(&g, conv.layout, values(&wv), values(&gv)), input)
            }
            _ => burn_ops::input_grad::<Self>(weight, grad, input, conv),
        }
    }

    fn direct_conv3d_weight_grad(
        x: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        k: [usize; 3],
        conv: Conv,
    ) -> FloatTensor<Self> {
        let (x_dims, grad_dims) = (dims_first(conv.layout, dims5(&x)), dims_first(conv.layout, dims5(&grad)));
        let weight = [grad_dims[1], x_dims[1], k[0], k[1], k[2]];
        let g = geometry(x_dims, weight, conv);
        match (contiguous_f32(&x), contiguous_f32(&grad)) {
            (Some(xv), Some(gv)) if g.output().is_some() => {
                flex(kernel::weight_grad(&g, conv.layout, values(&xv), values(&gv)), weight)
            }
            _ => burn_ops::weight_grad::<Self>(x, grad, k, conv),
        }
    }
}

impl<B: Backend + DirectConv3dOps, C: CheckpointStrategy> DirectConv3dOps for Autodiff<B, C> {
    fn direct_conv3d(x: FloatTensor<Self>, weight: FloatTensor<Self>, conv: Conv) -> FloatTensor<Self> {
        #[derive(Debug)]
        struct Forward;

        impl<B: Backend + DirectConv3dOps> Backward<B, 2> for Forward {
            type State = (FloatTensor<B>, FloatTensor<B>, Conv);

            fn backward(self, ops: Ops<Self::State, 2>, grads: &mut Gradients, _: &mut Checkpointer) {
                let [node_x, node_w] = ops.parents;
                let grad = grads.consume::<B>(&ops.node);
                let (x, weight, conv) = ops.state;
                let [_, _, kd, kh, kw] = weight.shape().dims::<5>();
                if let Some(node) = node_x {
                    let input = x.shape().dims::<5>();
                    grads.register::<B>(node.id, B::direct_conv3d_input_grad(weight, grad.clone(), input, conv));
                }
                if let Some(node) = node_w {
                    grads.register::<B>(node.id, B::direct_conv3d_weight_grad(x, grad, [kd, kh, kw], conv));
                }
            }
        }

        match Forward.prepare::<C>([x.node(), weight.node()]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let (x, weight) = (x.into_primitive(), weight.into_primitive());
                let out = B::direct_conv3d(x.clone(), weight.clone(), conv);
                prep.finish((x, weight, conv), out)
            }
            OpsKind::UnTracked(prep) => {
                prep.finish(B::direct_conv3d(x.into_primitive(), weight.into_primitive(), conv))
            }
        }
    }

    fn direct_conv3d_input_grad(
        weight: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        input: [usize; 5],
        conv: Conv,
    ) -> FloatTensor<Self> {
        // Used as the transposed convolution's forward: y = Aᵀ grad. Its backward for an
        // upstream G: d/d grad = A G, d/d weight = d <A G, grad> / d weight.
        #[derive(Debug)]
        struct Transposed;

        impl<B: Backend + DirectConv3dOps> Backward<B, 2> for Transposed {
            type State = (FloatTensor<B>, FloatTensor<B>, Conv);

            fn backward(self, ops: Ops<Self::State, 2>, grads: &mut Gradients, _: &mut Checkpointer) {
                let [node_w, node_g] = ops.parents;
                let upstream = grads.consume::<B>(&ops.node);
                let (weight, grad, conv) = ops.state;
                let [_, _, kd, kh, kw] = weight.shape().dims::<5>();
                if let Some(node) = node_w {
                    grads.register::<B>(
                        node.id,
                        B::direct_conv3d_weight_grad(upstream.clone(), grad, [kd, kh, kw], conv),
                    );
                }
                if let Some(node) = node_g {
                    grads.register::<B>(node.id, B::direct_conv3d(upstream, weight, conv));
                }
            }
        }

        match Transposed.prepare::<C>([weight.node(), grad.node()]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let (weight, grad) = (weight.into_primitive(), grad.into_primitive());
                let out = B::direct_conv3d_input_grad(weight.clone(), grad.clone(), input, conv);
                prep.finish((weight, grad, conv), out)
            }
            OpsKind::UnTracked(prep) => {
                prep.finish(B::direct_conv3d_input_grad(weight.into_primitive(), grad.into_primitive(), input, conv))
            }
        }
    }

    fn direct_conv3d_weight_grad(
        x: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        k: [usize; 3],
        conv: Conv,
    ) -> FloatTensor<Self> {
        // Only ever called inside a backward pass: no second-order graph.
        #[derive(Debug)]
        struct WeightGrad;

        impl<B: Backend> Backward<B, 2> for WeightGrad {
            type State = ();

            fn backward(self, _: Ops<Self::State, 2>, _: &mut Gradients, _: &mut Checkpointer) {}
        }

        let out = B::direct_conv3d_weight_grad(x.primitive().clone(), grad.primitive().clone(), k, conv);
        WeightGrad.prepare::<C>([x.node(), grad.node()]).compute_bound().stateless(out)
    }
}
