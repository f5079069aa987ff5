//! The datasets of a DeformNet run, built from its config: the training targets with the
//! template sampler the config names, held-out targets for validation, and the correspondence
//! store of the EMD loss.

use std::sync::Arc;

use burn::tensor::Device;

use super::CorrespondenceStore;
use super::deformnet::{DeformTrainConfig, PointLoss, TemplateChoice, TrainData};
use crate::Result;
use crate::data::batch::{
    DatasetConfig, ImageConfig, Mixture, RandomSameCategory, ShapeViewDataset, TemplatePool, TemplateSampler,
};
use crate::data::cache::ShapeCache;
use crate::data::{ShapeRecord, Skipped};
use crate::progress::Progress;
use crate::retrieval::{Embedder, RETRIEVAL_CANDIDATES, RetrievalIndex, RetrievalSampler};

/// [`TrainData`] and what was left out building it.
pub struct BuiltTrainData {
    /// The datasets built.
    pub data: TrainData,
    /// Training shapes that cannot serve as templates (missing or damaged cache entries).
    pub skipped_templates: Vec<Skipped>,
    /// Targets left out of the training or validation set.
    pub skipped_targets: Vec<Skipped>,
}

/// Builds the datasets of a run of `config`: every `train` record is a target and a template
/// candidate, drawn by the config's [`TemplateChoice`] (the retrieval run's index and
/// embedder, loaded on `device`); `validation` records are held-out targets, each shown a fixed
/// view (seed + 1, so not the first epoch's) with a template retrieved for that image.
///
/// # Errors
/// A retrieval run that does not load, a cache without a correspondence folder for the EMD
/// loss, and dataset items that fail to build.
pub fn build_train_data(
    train: &[&ShapeRecord],
    validation: &[&ShapeRecord],
    cache: &ShapeCache,
    config: &DeformTrainConfig,
    device: &Device,
    progress: Arc<dyn Progress + Send + Sync>,
) -> Result<BuiltTrainData> {
    let (pool, skipped_templates) = TemplatePool::cached(train, cache);
    let image = ImageConfig { size: config.model.image_size() as u32, ..ImageConfig::default() };
    let data_config = DatasetConfig { image, dense_targets: false, seed: config.seed };
    let mut skipped_targets = Vec::new();
    let mut build = |records: &[&ShapeRecord], sampler: Box<dyn TemplateSampler>, seed: u64| {
        let config = DatasetConfig { seed, ..data_config };
        let (d, skipped) =
            ShapeViewDataset::new(records, cache.clone(), pool.clone(), sampler, config, progress.clone())?;
        skipped_targets.extend(skipped);
        Ok::<_, crate::Error>(d)
    };
    let random = |seed| Box::new(RandomSameCategory { seed }) as Box<dyn TemplateSampler>;
    let val_seed = config.seed + 1;
    let (train_set, validation) = match &config.templates {
        TemplateChoice::RandomSameCategory => {
            (build(train, random(config.seed), config.seed)?, build(validation, random(val_seed), val_seed)?)
        }
        TemplateChoice::Retrieval { index: run, random_fraction } => {
            let retrieval = RetrievalIndex::load(run)?;
            let embedder = Embedder::load(run, device)?;
            let sampler = RetrievalSampler::for_index(&retrieval, RETRIEVAL_CANDIDATES, config.seed)?;
            let sampler: Box<dyn TemplateSampler> = if *random_fraction > 0.0 {
                Box::new(Mixture {
                    first: Box::new(sampler),
                    second: random(config.seed),
                    first_fraction: 1.0 - random_fraction,
                    seed: config.seed,
                })
            } else {
                Box::new(sampler)
            };
            let train_set = build(train, sampler, config.seed)?;
            // The validation targets are not in the index: query with the image they are shown.
            let probe = build(validation, random(val_seed), val_seed)?;
            let sampler = RetrievalSampler::for_images(&retrieval, &embedder, &probe, 0, val_seed)?;
            (train_set, probe.with_sampler(Box::new(sampler)))
        }
    };
    let validation = (!validation.is_empty()).then(|| Arc::new(validation));
    let correspondences =
        (config.loss == PointLoss::EmdCorrespondence).then(|| CorrespondenceStore::in_cache(cache)).transpose()?;
    let data = TrainData { train: Arc::new(train_set), validation, correspondences };
    Ok(BuiltTrainData { data, skipped_templates, skipped_targets })
}
