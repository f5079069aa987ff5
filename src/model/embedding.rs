//! The retrieval embedding: an Inception trunk and a linear head to unit-length vectors.

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;

use super::inception::{InceptionTrunk, InceptionTrunkConfig};

#[derive(Config, Debug, PartialEq)]
pub struct EmbeddingNetConfig {
    pub trunk: InceptionTrunkConfig,
    /// Embedding dimension D.
    #[config(default = 128)]
    pub dim: usize,
}

/// Image -> L2-normalized embedding.
#[derive(Module, Debug)]
pub struct EmbeddingNet {
    trunk: InceptionTrunk,
    head: Linear,
}

impl EmbeddingNetConfig {
    /// GoogLeNet trunk, 224 px, D = 128.
    pub fn paper() -> Self {
        EmbeddingNetConfig::new(InceptionTrunkConfig::paper())
    }

    /// The small trunk, 64 px, D = 128.
    pub fn small() -> Self {
        EmbeddingNetConfig::new(InceptionTrunkConfig::small())
    }

    /// Side of the square input image.
    pub fn input_size(&self) -> usize {
        self.trunk.input_size
    }

    pub fn validate(&self) -> crate::Result<()> {
        if self.dim == 0 {
            return Err(crate::Error::InvalidArgument("embedding dimension must be positive".into()));
        }
        self.trunk.validate()
    }

    pub fn init(&self, device: &Device) -> EmbeddingNet {
        EmbeddingNet {
            trunk: self.trunk.init(device),
            head: LinearConfig::new(self.trunk.output_features(), self.dim).init(device),
        }
    }
}

impl EmbeddingNet {
    pub fn trunk(&self) -> &InceptionTrunk {
        &self.trunk
    }

    /// # Shapes
    /// - `images`: `[batch, 3, size, size]` (see the retrieval preprocessing)
    /// - returns `[batch, dim]`, each row of unit length
    pub fn forward(&self, images: Tensor<4>) -> Tensor<2> {
        l2_normalize(self.head.forward(self.trunk.forward(images)))
    }
}

/// Rows scaled to unit length (a row of zeros stays near zero).
///
/// # Shapes
/// - `x`: `[n, d]`; returns `[n, d]`
pub fn l2_normalize(x: Tensor<2>) -> Tensor<2> {
    let norm = x.clone().powf_scalar(2.0).sum_dim(1).add_scalar(1e-12).sqrt();
    x / norm
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Distribution;

    #[test]
    fn small_embedding_rows_have_unit_length() {
        let device = Device::flex();
        let config = EmbeddingNetConfig::small();
        let net = config.init(&device);
        let x = Tensor::random([3, 3, 64, 64], Distribution::Default, &device);
        let y = net.forward(x);
        assert_eq!(y.dims(), [3, 128]);
        let norms = y.powf_scalar(2.0).sum_dim(1).into_data().try_to_vec::<f32>().unwrap();
        for n in norms {
            assert!((n - 1.0).abs() < 1e-4, "{n}");
        }
    }

    #[test]
    fn l2_normalize_matches_the_closed_form() {
        let device = Device::flex();
        let x = Tensor::<2>::from_data(TensorData::new(vec![3.0f32, 4.0, 0.0, 2.0], [2, 2]), &device);
        let y = l2_normalize(x).into_data().try_to_vec::<f32>().unwrap();
        let want = [0.6, 0.8, 0.0, 1.0];
        for (a, b) in y.iter().zip(want) {
            assert!((a - b).abs() < 1e-6, "{y:?}");
        }
    }
}
