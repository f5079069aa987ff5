//! Host <-> tensor conversions shared by the subcommands.

use burn::tensor::{Device, Tensor, TensorData};

use deformnet::Result;
use deformnet::ops::host::{read_scalar, read_vec};

/// Flat `x, y, z, ...` coordinates as one `[1, N, 3]` cloud on `device`.
pub fn cloud_tensor(flat: &[f32], device: &Device) -> Tensor<3> {
    Tensor::from_data(TensorData::new(flat.to_vec(), [1, flat.len() / 3, 3]), device)
}

/// Every value of `t`, as f32, row major.
pub fn read_f32<const D: usize>(t: Tensor<D>) -> Result<Vec<f32>> {
    read_vec("deformnet", t)
}

/// The first value of a reduced result.
pub fn scalar(t: Tensor<1>) -> Result<f64> {
    read_scalar("deformnet", t)
}
