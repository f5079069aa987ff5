//! Tests of the Chamfer ops against references this code did not produce: tests/refdata
//! (PyTorch / SciPy), a naive O(NM) implementation, central finite differences, closed forms.

mod closed_form;
mod errors;
mod finite_diff;
mod fscore;
mod naive;
mod options_matrix;
mod refdata;
mod tiled;
mod wgpu;

use burn::tensor::{DType, Device, Int, Tensor, TensorData};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[allow(deprecated)]
pub(super) fn ndarray() -> Device {
    Device::ndarray()
}

pub(super) fn tensor3(data: &[f64], shape: [usize; 3], device: &Device, dtype: DType) -> Tensor<3> {
    Tensor::from_data(TensorData::new(data.to_vec(), shape), (device, dtype))
}

pub(super) fn to_f64<const D: usize>(t: Tensor<D>) -> Vec<f64> {
    t.inner().into_data().convert::<f64>().try_into_vec::<f64>().unwrap()
}

pub(super) fn to_i64(t: Tensor<2, Int>) -> Vec<i64> {
    t.into_data().convert::<i64>().try_into_vec::<i64>().unwrap()
}

/// `b * p * 3` coordinates uniform in `[0, 1)`.
pub(super) fn random_cloud(seed: u64, b: usize, p: usize) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..b * p * 3).map(|_| rng.random::<f64>()).collect()
}

/// Puts `value` on every padded coordinate: the ops must ignore padding whatever it holds.
pub(super) fn poison_padding(data: &mut [f64], p: usize, lengths: &[usize], value: f64) {
    for (b, &l) in lengths.iter().enumerate() {
        for v in &mut data[(b * p + l) * 3..(b + 1) * p * 3] {
            *v = value;
        }
    }
}

pub(super) use crate::testing::refdata;

/// A `.npy` file of the reference data: its shape and values.
pub(super) fn read_npy<T: npyz::Deserialize>(name: &str) -> (Vec<usize>, Vec<T>) {
    let path = refdata(name);
    let file = std::fs::File::open(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let npy = npyz::NpyFile::new(std::io::BufReader::new(file)).unwrap();
    let shape = npy.shape().iter().map(|&d| d as usize).collect();
    (shape, npy.into_vec::<T>().unwrap())
}

/// `|a - b| <= rel * |b| + abs` for every element, with the worst offender in the message.
pub(super) fn assert_close(what: &str, a: &[f64], b: &[f64], rel: f64, abs: f64) {
    assert_eq!(a.len(), b.len(), "{what}: lengths differ");
    let worst = a
        .iter()
        .zip(b)
        .enumerate()
        .map(|(i, (x, y))| (i, (x - y).abs() - (rel * y.abs() + abs)))
        .max_by(|p, q| p.1.total_cmp(&q.1));
    if let Some((i, excess)) = worst {
        assert!(
            excess <= 0.0,
            "{what}: element {i}: {} vs reference {} (tolerance rel {rel:e} abs {abs:e})",
            a[i],
            b[i]
        );
    }
}
