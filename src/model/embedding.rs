//! The retrieval embedding: an Inception trunk and a linear head to unit-length vectors, with
//! an optional auxiliary category classifier on the embedding (used only in training, in the
//! spirit of GoogLeNet's auxiliary heads).

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;

use super::inception::{InceptionTrunk, InceptionTrunkConfig};

/// Configuration of an `EmbeddingNet`.
#[derive(Config, Debug, PartialEq)]
pub struct EmbeddingNetConfig {
    /// The Inception trunk (its `input_size` is the embedding's input size).
    pub trunk: InceptionTrunkConfig,
    /// Embedding dimension D.
    #[config(default = 128)]
    pub dim: usize,
    /// Classes of the auxiliary category classifier on the embedding; `None`: no classifier
    /// (configs saved before it existed read `None`).
    pub categories: Option<usize>,
}

/// Image -> L2-normalized embedding.
#[derive(Module, Debug)]
pub struct EmbeddingNet {
    trunk: InceptionTrunk,
    head: Linear,
    category_head: Option<Linear>,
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

    /// Checks the dimension, the classifier's class count and the trunk.
    pub fn validate(&self) -> crate::Result<()> {
        if self.dim == 0 {
            return Err(crate::Error::InvalidArgument("embedding dimension must be positive".into()));
        }
        if self.categories.is_some_and(|c| c < 2) {
            return Err(crate::Error::InvalidArgument(format!(
                "the category classifier needs 2 classes or more, got {:?}",
                self.categories
            )));
        }
        self.trunk.validate()
    }

    /// A fresh, randomly initialized network.
    pub fn init(&self, device: &Device) -> EmbeddingNet {
        EmbeddingNet {
            trunk: self.trunk.init(device),
            head: LinearConfig::new(self.trunk.output_features(), self.dim).init(device),
            category_head: self.categories.map(|c| LinearConfig::new(self.dim, c).init(device)),
        }
    }
}

impl EmbeddingNet {
    /// The Inception trunk.
    pub fn trunk(&self) -> &InceptionTrunk {
        &self.trunk
    }

    /// # Shapes
    /// - `images`: `[batch, 3, size, size]` (see the retrieval preprocessing)
    /// - returns `[batch, dim]`, each row of unit length
    pub fn forward(&self, images: Tensor<4>) -> Tensor<2> {
        l2_normalize(self.head.forward(self.trunk.forward(images)))
    }

    /// Category logits of embeddings from [`EmbeddingNet::forward`]; `None` without a classifier.
    /// The embeddings are scaled by [`CATEGORY_LOGIT_SCALE`] first: unit vectors alone give
    /// logits too flat for a softmax to become confident.
    ///
    /// # Shapes
    /// - `embeddings`: `[batch, dim]`
    /// - returns `[batch, categories]`
    pub fn category_logits(&self, embeddings: Tensor<2>) -> Option<Tensor<2>> {
        self.category_head.as_ref().map(|h| h.forward(embeddings.mul_scalar(CATEGORY_LOGIT_SCALE)))
    }
}

/// See [`EmbeddingNet::category_logits`].
pub const CATEGORY_LOGIT_SCALE: f32 = 8.0;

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
        assert!(net.category_logits(y.clone()).is_none());
        let norms = y.powf_scalar(2.0).sum_dim(1).into_data().try_to_vec::<f32>().unwrap();
        for n in norms {
            assert!((n - 1.0).abs() < 1e-4, "{n}");
        }
    }

    #[test]
    fn the_category_classifier_is_a_linear_map_of_the_scaled_embedding() {
        let device = Device::flex();
        let config = EmbeddingNetConfig { categories: Some(5), ..EmbeddingNetConfig::small() };
        let net = config.init(&device);
        let e = Tensor::<2>::random([2, 128], Distribution::Default, &device);
        let logits = net.category_logits(e.clone()).unwrap();
        assert_eq!(logits.dims(), [2, 5]);
        // Naive: W^T (s e) + b from the head's own parameters.
        let head = net.category_head.as_ref().unwrap();
        let w = head.weight.val().into_data().try_to_vec::<f32>().unwrap(); // [128, 5]
        let b = head.bias.as_ref().unwrap().val().into_data().try_to_vec::<f32>().unwrap();
        let e = e.into_data().try_to_vec::<f32>().unwrap();
        let got = logits.into_data().try_to_vec::<f32>().unwrap();
        for r in 0..2 {
            for c in 0..5 {
                let want: f32 =
                    (0..128).map(|k| CATEGORY_LOGIT_SCALE * e[r * 128 + k] * w[k * 5 + c]).sum::<f32>() + b[c];
                assert!((got[r * 5 + c] - want).abs() < 1e-3, "{r} {c}: {} vs {want}", got[r * 5 + c]);
            }
        }
        assert!(EmbeddingNetConfig { categories: Some(1), ..EmbeddingNetConfig::small() }.validate().is_err());
    }

    #[test]
    fn a_config_saved_without_the_classifier_reads_none() {
        let mut json = serde_json::to_value(EmbeddingNetConfig::small()).unwrap();
        json.as_object_mut().unwrap().remove("categories");
        let config: EmbeddingNetConfig = serde_json::from_value(json).unwrap();
        assert_eq!(config, EmbeddingNetConfig::small());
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
