//! Host <-> tensor conversions shared by the subcommands.

use burn::tensor::{Device, Tensor, TensorData};

use deformnet::{Error, Result};

/// Flat `x, y, z, ...` coordinates as one `[1, N, 3]` cloud on `device`.
pub fn cloud_tensor(flat: &[f32], device: &Device) -> Tensor<3> {
    Tensor::from_data(TensorData::new(flat.to_vec(), [1, flat.len() / 3, 3]), device)
}

/// Every value of `t`, as f32, row major.
pub fn read_f32<const D: usize>(t: Tensor<D>) -> Result<Vec<f32>> {
    let backend = format!("{:?}", t.device());
    t.into_data().convert::<f32>().try_to_vec::<f32>().map_err(|e| Error::Backend {
        backend,
        message: format!("reading a result back from the device: {e:?}"),
    })
}

/// The first value of a reduced result.
pub fn scalar(t: Tensor<1>) -> Result<f64> {
    let v = read_f32(t)?;
    v.first().map(|&x| f64::from(x)).ok_or_else(|| Error::InvalidArgument("a reduced result was empty".into()))
}
