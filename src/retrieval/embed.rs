use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::prelude::*;
use image::RgbaImage;
use rayon::prelude::*;

use crate::data::batch::{ImageConfig, load_view_image, preprocess_rgba};
use crate::model::embedding::{EmbeddingNet, EmbeddingNetConfig};
use crate::ops::host::read_vec;
use crate::{Error, Result};

/// The embedding network's weights in a run folder (burnpack).
pub const EMBEDDING_WEIGHTS_FILE: &str = "embedding.bpk";
/// Its config (JSON), beside the weights.
pub const EMBEDDING_CONFIG_FILE: &str = "embedding.json";

/// Images per forward pass when embedding many.
const EMBED_BATCH: usize = 64;

/// An embedding network in inference mode with its preprocessing.
#[derive(Debug)]
pub struct Embedder {
    net: EmbeddingNet,
    config: EmbeddingNetConfig,
    device: Device,
}

impl Embedder {
    /// `net` is switched to inference (batch-norm running statistics, no autodiff).
    pub fn new(net: &EmbeddingNet, config: EmbeddingNetConfig, device: &Device) -> Self {
        Embedder { net: net.valid().to_device(device), config, device: device.clone() }
    }

    /// Loads the network saved in `run` onto `device` (any backend).
    pub fn load(run: impl AsRef<Path>, device: &Device) -> Result<Self> {
        let run = run.as_ref();
        let config_path = run.join(EMBEDDING_CONFIG_FILE);
        let config: EmbeddingNetConfig = crate::io::read_json(&config_path, "an embedding network config")?;
        config.validate().map_err(|e| e.in_file(&config_path))?;
        let weights = weights_path(run);
        let net = config
            .init(device)
            .try_load_file(&weights)
            .map_err(|e| Error::format(&weights, format!("cannot load the embedding weights: {e}")))?;
        Ok(Self::new(&net, config, device))
    }

    /// Writes the config and the weights into `run` (each atomically).
    pub fn save_net(net: &EmbeddingNet, config: &EmbeddingNetConfig, run: &Path) -> Result<()> {
        // `valid` first: it merges the batch-norm running statistics that training threads keep
        // apart (saving the module itself would write stale ones); parameter ids are kept.
        save_module_atomic(net.valid(), &weights_path(run))?;
        crate::io::write_json(run.join(EMBEDDING_CONFIG_FILE), config, "the embedding config")
    }

    /// The embedding network's config.
    pub fn config(&self) -> &EmbeddingNetConfig {
        &self.config
    }

    /// The preprocessing of this network's inputs (size from the config, white background).
    pub fn image_config(&self) -> ImageConfig {
        image_config(&self.config)
    }

    /// Embeddings of preprocessed inputs (`3 * size * size` each), `n * dim` values.
    pub fn embed_inputs(&self, inputs: &[Vec<f32>]) -> Result<Vec<f32>> {
        let s = self.config.input_size();
        let mut out = Vec::with_capacity(inputs.len() * self.config.dim);
        for chunk in inputs.chunks(EMBED_BATCH) {
            let flat: Vec<f32> = chunk.concat();
            let x = Tensor::<4>::from_data(TensorData::new(flat, [chunk.len(), 3, s, s]), &self.device);
            out.extend(read_vec::<f32, 2, _>("embed", self.net.forward(x))?);
        }
        Ok(out)
    }

    /// Embeddings of RGBA renderings (preprocessed here), `n * dim` values.
    pub fn embed_rgba(&self, images: &[RgbaImage]) -> Result<Vec<f32>> {
        let config = self.image_config();
        let inputs: Vec<Vec<f32>> = images.par_iter().map(|im| preprocess_rgba(im, &config)).collect();
        self.embed_inputs(&inputs)
    }

    /// The embedding of an image file of any size, and a warning when it was not 137 x 137.
    pub fn embed_file(&self, path: &Path) -> Result<(Vec<f32>, Option<String>)> {
        let (input, warning) = load_view_image(path, &self.image_config())?;
        Ok((self.embed_inputs(&[input])?, warning))
    }
}

/// The preprocessing every image gets before `config`'s network.
pub fn image_config(config: &EmbeddingNetConfig) -> ImageConfig {
    ImageConfig { size: config.input_size() as u32, ..ImageConfig::default() }
}

fn weights_path(run: &Path) -> PathBuf {
    run.join(EMBEDDING_WEIGHTS_FILE)
}

/// Burnpack through a temporary name in the same folder, then a rename.
pub(crate) fn save_module_atomic<M: Module>(module: M, path: &Path) -> Result<()> {
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("module.bpk");
    let tmp = path.with_file_name(format!(".tmp-{name}"));
    module.save_file(&tmp).map_err(|e| Error::format(&tmp, format!("cannot write: {e}")))?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::inception::{BranchWidths, InceptionTrunkConfig};

    fn tiny() -> Embedder {
        let trunk = InceptionTrunkConfig::new(16, 3, [4, 4], vec![vec![BranchWidths::new(2, [2, 2], [2, 2], 2)]]);
        let config = EmbeddingNetConfig::new(trunk).with_dim(8);
        let device = Device::flex();
        Embedder::new(&config.init(&device), config, &device)
    }

    #[test]
    fn a_query_of_another_size_is_resized_and_bad_files_are_clear_errors() {
        let dir = tempfile::tempdir().unwrap();
        let embedder = tiny();
        let odd = dir.path().join("odd.png");
        RgbaImage::from_pixel(50, 30, image::Rgba([10, 200, 30, 255])).save(&odd).unwrap();
        let (e, warning) = embedder.embed_file(&odd).unwrap();
        assert_eq!(e.len(), 8);
        assert!(warning.unwrap().contains("50 x 30"));
        // The same picture at 137 x 137 (one colour, so resizing is exact) embeds the same.
        let square = dir.path().join("square.png");
        RgbaImage::from_pixel(137, 137, image::Rgba([10, 200, 30, 255])).save(&square).unwrap();
        let (e2, w2) = embedder.embed_file(&square).unwrap();
        assert!(w2.is_none());
        for (a, b) in e.iter().zip(&e2) {
            assert!((a - b).abs() < 1e-5);
        }

        let text = dir.path().join("notes.png");
        std::fs::write(&text, "not an image").unwrap();
        let err = embedder.embed_file(&text).unwrap_err().to_string();
        assert!(err.contains("notes.png") && err.contains("not a readable image"), "{err}");
        let missing = dir.path().join("missing.png");
        let err = embedder.embed_file(&missing).unwrap_err().to_string();
        assert!(err.contains("missing.png"), "{err}");
    }

    #[test]
    fn a_saved_network_loads_to_the_same_embeddings() {
        let dir = tempfile::tempdir().unwrap();
        let embedder = tiny();
        Embedder::save_net(&embedder.net, &embedder.config, dir.path()).unwrap();
        let back = Embedder::load(dir.path(), &Device::flex()).unwrap();
        let im = vec![RgbaImage::from_fn(20, 20, |x, y| image::Rgba([(x * 12) as u8, (y * 12) as u8, 90, 255]))];
        let want = embedder.embed_rgba(&im).unwrap();
        assert_eq!(want, back.embed_rgba(&im).unwrap());
        // Another backend reads the same file.
        #[allow(deprecated)]
        let other = Embedder::load(dir.path(), &Device::ndarray()).unwrap().embed_rgba(&im).unwrap();
        for (a, b) in want.iter().zip(&other) {
            assert!((a - b).abs() < 1e-4, "{a} vs {b}");
        }
        assert!(Embedder::load(dir.path().join("nothing"), &Device::flex()).is_err());
    }

    #[test]
    fn trained_batch_norm_statistics_survive_the_checkpoint() {
        let config = EmbeddingNetConfig::small().with_dim(8);
        let ad = Device::flex().autodiff();
        let net = config.init(&ad);
        let x = Tensor::<4>::random([4, 3, 64, 64], burn::tensor::Distribution::Default, &ad);
        let _ = net.forward(x.clone()); // training mode: updates the running statistics
        let dir = tempfile::tempdir().unwrap();
        Embedder::save_net(&net, &config, dir.path()).unwrap();
        let plain = Device::flex();
        let inputs: Vec<Vec<f32>> =
            x.inner().into_data().try_to_vec::<f32>().unwrap().chunks(3 * 64 * 64).map(<[f32]>::to_vec).collect();
        let in_memory = Embedder::new(&net, config.clone(), &plain).embed_inputs(&inputs).unwrap();
        assert_eq!(in_memory, Embedder::load(dir.path(), &plain).unwrap().embed_inputs(&inputs).unwrap());
    }
}
