//! LeakyReLU with a one-pass backward.
//!
//! burn 0.22's autodiff has no LeakyReLU of its own: it records the default composition
//! (`lower_elem`, `mul_scalar`, `mask_where`), whose backward is two masked selects, a scaled
//! copy and a sum, single-threaded on flex: several passes over every activation of the
//! network. Here the activation is a backend extension: the forward is the backend's own
//! `leaky_relu` (fused on flex), the backward one pass `grad * (x >= 0 ? 1 : slope)` (threaded
//! on flex f32; burn's ops elsewhere). Same values and gradients as
//! `burn::tensor::activation::leaky_relu`, including the gradient 1 at `x = 0`.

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
use burn::backend::{Backend, Cube, Dispatch, Flex, TensorMetadata, backend_extension};
use burn::tensor::{Tensor, TensorData};

use crate::ops::flex_slices::{contiguous_f32, values};

/// `x` where `x >= 0`, else `negative_slope * x`, as `burn::tensor::activation::leaky_relu`,
/// with a backward of one pass (see the module docs).
///
/// # Shapes
/// - x: any; the output has its shape.
pub fn leaky_relu<const D: usize>(x: Tensor<D>, negative_slope: f64) -> Tensor<D> {
    Tensor::from_dispatch(<Dispatch as LeakyReluOps>::leaky_relu_fused(x.into_dispatch(), negative_slope))
}

/// The activation and its input gradient.
#[backend_extension(Flex, NdArray, Cube, Autodiff)]
pub trait LeakyReluOps: Backend {
    /// `x >= 0 ? x : slope x`.
    fn leaky_relu_fused(x: FloatTensor<Self>, negative_slope: f64) -> FloatTensor<Self>;
    /// `grad * (x >= 0 ? 1 : slope)`.
    fn leaky_relu_input_grad(x: FloatTensor<Self>, grad: FloatTensor<Self>, negative_slope: f64) -> FloatTensor<Self>;
}

/// burn's own ops, for the backends (and flex dtypes) without a loop here.
mod burn_ops {
    use super::*;

    pub fn forward<B: Backend>(x: FloatTensor<B>, negative_slope: f64) -> FloatTensor<B> {
        B::leaky_relu(x, negative_slope.into())
    }

    pub fn input_grad<B: Backend>(x: FloatTensor<B>, grad: FloatTensor<B>, negative_slope: f64) -> FloatTensor<B> {
        let bool_dtype = burn::backend::get_or_init_device_settings::<B>(&x.device()).bool_dtype;
        let negative = B::float_lower_elem(x, 0f32.into(), bool_dtype);
        let scaled = B::float_mul_scalar(grad.clone(), negative_slope.into());
        B::float_mask_where(grad, negative, scaled)
    }
}

macro_rules! burn_ops_backend {
    ($($backend:ty),*) => {$(
        impl LeakyReluOps for $backend {
            fn leaky_relu_fused(x: FloatTensor<Self>, negative_slope: f64) -> FloatTensor<Self> {
                burn_ops::forward::<Self>(x, negative_slope)
            }
            fn leaky_relu_input_grad(
                x: FloatTensor<Self>,
                grad: FloatTensor<Self>,
                negative_slope: f64,
            ) -> FloatTensor<Self> {
                burn_ops::input_grad::<Self>(x, grad, negative_slope)
            }
        }
    )*};
}

burn_ops_backend!(NdArray, Cube);

impl LeakyReluOps for Flex {
    fn leaky_relu_fused(x: FloatTensor<Self>, negative_slope: f64) -> FloatTensor<Self> {
        burn_ops::forward::<Self>(x, negative_slope)
    }

    fn leaky_relu_input_grad(x: FloatTensor<Self>, grad: FloatTensor<Self>, negative_slope: f64) -> FloatTensor<Self> {
        let (x, grad) = match (contiguous_f32(&x), contiguous_f32(&grad)) {
            (Some(xc), Some(gc)) if x.shape() == grad.shape() => (xc, gc),
            _ => return burn_ops::input_grad::<Self>(x, grad, negative_slope),
        };
        let out =
            deformnet_kernels::activation::leaky_relu_input_grad(values(&x), values(&grad), negative_slope as f32);
        FlexTensor::from_data(TensorData::new(out, x.shape()))
    }
}

impl<B: Backend + LeakyReluOps, C: CheckpointStrategy> LeakyReluOps for Autodiff<B, C> {
    fn leaky_relu_fused(x: FloatTensor<Self>, negative_slope: f64) -> FloatTensor<Self> {
        #[derive(Debug)]
        struct Leaky;

        impl<B: Backend + LeakyReluOps> Backward<B, 1> for Leaky {
            type State = (FloatTensor<B>, f64);

            fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _: &mut Checkpointer) {
                let [node] = ops.parents;
                let grad = grads.consume::<B>(&ops.node);
                let (x, slope) = ops.state;
                if let Some(node) = node {
                    grads.register::<B>(node.id, B::leaky_relu_input_grad(x, grad, slope));
                }
            }
        }

        match Leaky.prepare::<C>([x.node()]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let x = x.into_primitive();
                let out = B::leaky_relu_fused(x.clone(), negative_slope);
                prep.finish((x, negative_slope), out)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::leaky_relu_fused(x.into_primitive(), negative_slope)),
        }
    }

    fn leaky_relu_input_grad(x: FloatTensor<Self>, grad: FloatTensor<Self>, negative_slope: f64) -> FloatTensor<Self> {
        // Only ever called inside a backward pass: no second-order graph.
        #[derive(Debug)]
        struct InputGrad;

        impl<B: Backend> Backward<B, 2> for InputGrad {
            type State = ();

            fn backward(self, _: Ops<Self::State, 2>, _: &mut Gradients, _: &mut Checkpointer) {}
        }

        let out = B::leaky_relu_input_grad(x.primitive().clone(), grad.primitive().clone(), negative_slope);
        InputGrad.prepare::<C>([x.node(), grad.node()]).compute_bound().stateless(out)
    }
}

#[cfg(test)]
mod tests {
    use burn::tensor::{Device, Distribution, Tensor, activation};

    /// Values and gradients as burn's own composition on every backend, zeros included.
    #[test]
    fn matches_burn_leaky_relu_forward_and_gradient() {
        #[allow(deprecated)]
        let mut devices = vec![Device::flex().autodiff(), Device::ndarray().autodiff()];
        devices.extend(crate::backend::test_wgpu_device().map(|d| d.autodiff()));
        for device in devices {
            device.seed(7);
            let x = Tensor::<4>::random([2, 3, 5, 7], Distribution::Normal(0.0, 1.0), &device);
            // Exact zeros, where the two formulas could disagree on the derivative.
            let x = x.clone().mask_fill(x.clone().abs().lower_elem(0.1), 0.0);
            let upstream = Tensor::<4>::random([2, 3, 5, 7], Distribution::Normal(0.0, 1.0), &device);
            let ours_x = x.clone().require_grad();
            let ours = super::leaky_relu(ours_x.clone(), 0.2);
            let theirs_x = x.clone().require_grad();
            let theirs = activation::leaky_relu(theirs_x.clone(), 0.2);
            ours.clone().into_data().assert_approx_eq::<f32>(&theirs.clone().into_data(), Default::default());
            let g_ours = ours_x.grad(&(ours * upstream.clone()).sum().backward()).expect("a gradient");
            let g_theirs = theirs_x.grad(&(theirs * upstream).sum().backward()).expect("a gradient");
            let (g_ours, g_theirs) = (g_ours.into_data(), g_theirs.into_data());
            g_ours.assert_approx_eq::<f32>(&g_theirs, Default::default());
            // The test means something only if both signs and zeros occur.
            let xs = x.into_data().to_vec::<f32>().expect("f32 values");
            assert!(xs.contains(&0.0) && xs.iter().any(|&v| v < 0.0) && xs.iter().any(|&v| v > 0.0));
        }
    }
}
