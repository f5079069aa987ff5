//! Reading tensors back to the host: the one place where a failed read becomes an [`Error`].

use burn::tensor::kind::Basic;
use burn::tensor::{Element, Tensor};

use crate::{Error, Result};

/// Every value of `t`, row major, converted to `E` (f32/f64 for floats, i64 for indices and
/// counts; read a bool tensor as `.int()`: bool storage differs between backends).
///
/// `op` names the caller in the error, an [`Error::Backend`] naming the device.
pub fn read_vec<E: Element, const D: usize, K: Basic>(op: &'static str, t: Tensor<D, K>) -> Result<Vec<E>> {
    let device = t.device();
    t.try_into_vec_as::<E>().map_err(|e| Error::Backend {
        backend: format!("{device:?}"),
        message: format!("{op}: could not read tensor values back from the device: {e}"),
    })
}

/// The first value of a reduced result, as f64.
pub fn read_scalar<K: Basic>(op: &'static str, t: Tensor<1, K>) -> Result<f64> {
    read_vec::<f64, 1, K>(op, t)?.first().copied().ok_or_else(|| Error::shape(op, "the reduced result is empty"))
}

#[cfg(test)]
mod tests {
    use burn::tensor::{Device, Int, TensorData};

    use super::*;

    #[test]
    fn reads_floats_ints_and_scalars() {
        let device = Device::flex();
        let t = Tensor::<2>::from_data(TensorData::new(vec![0.5f32, -1.25, 3.0, 4.0], [2, 2]), &device);
        assert_eq!(read_vec::<f64, 2, _>("test", t).unwrap(), [0.5, -1.25, 3.0, 4.0]);
        let i = Tensor::<1, Int>::from_data(TensorData::new(vec![7i64, -2], [2]), &device);
        assert_eq!(read_vec::<i64, 1, _>("test", i).unwrap(), [7, -2]);
        let s = Tensor::<1>::from_data(TensorData::new(vec![2.5f32], [1]), &device);
        assert_eq!(read_scalar("test", s).unwrap(), 2.5);
        let empty = Tensor::<1>::from_data(TensorData::new(Vec::<f32>::new(), [0]), &device);
        assert!(read_scalar("test", empty).unwrap_err().to_string().contains("empty"));
    }
}
