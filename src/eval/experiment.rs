//! One evaluation end to end, callable from Rust: load the trained runs a plan names, scan the
//! dataset's test split, measure every method ([`evaluate_reconstruction`]) and gather what the
//! report needs ([`EvalReport`]). `deformnet eval` only turns its flags into an [`EvalPlan`].

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use burn::prelude::*;

use super::reconstruction::{EvalModels, EvalOptions, evaluate_reconstruction};
use super::report::{EvalReport, RunHeader, VariantRun};
use super::results::Method;
use crate::data::batch::{DatasetConfig, ImageConfig, ShapeViewDataset, TemplatePool, TemplateSampler};
use crate::data::cache::ShapeCache;
use crate::data::{Category, DatasetRoots, ShapeRecord, Subset, scan_rendered, spread};
use crate::model::DeformNet;
use crate::progress::Progress;
use crate::retrieval::{Embedder, RetrievalIndex};
use crate::train::deformnet::{DeformTrainConfig, PointLoss, TemplateChoice, load_trained};
use crate::{Error, Result};

/// A trained run under a name of the user's (an ablation variant of Table 2).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NamedRun {
    /// The variant's name, its column in Table 2.
    pub name: String,
    /// The variant's `deformnet train` run.
    pub run: PathBuf,
}

/// What one evaluation compares, on which data.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalPlan {
    /// A `deformnet train` run (its best checkpoint, else its newest): Ours.
    pub checkpoint: PathBuf,
    /// A run trained with random templates, for the No Rtrv column.
    pub no_retrieval_checkpoint: Option<PathBuf>,
    /// Ablation variants for Table 2, each on the same retrieved templates as Ours.
    pub variants: Vec<NamedRun>,
    /// A run trained with the EMD loss, for Table 3, on the same retrieved templates as Ours.
    pub emd_checkpoint: Option<PathBuf>,
    /// The retrieval run (embedding and train index); `None`: the one Ours was trained with.
    pub retrieval: Option<PathBuf>,
    /// The dataset's roots.
    pub dataset: DatasetRoots,
    /// The categories evaluated.
    pub categories: Vec<Category>,
    /// The `deformnet prepare` cache of the dataset.
    pub cache: PathBuf,
    /// The split; `None`: 3D-R2N2's (the last 20% of each category is the test split).
    pub split_file: Option<PathBuf>,
    /// At most this many test shapes (spread over the categories).
    pub limit: Option<usize>,
    /// Views evaluated per test shape.
    pub views: usize,
    /// Base seed of the view rounds and the template draws.
    pub seed: u64,
    /// How this evaluation was asked for, recorded in the report (the command line).
    pub command: String,
}

impl EvalPlan {
    /// Ours from `checkpoint` alone, every category, 5 views per test shape, seed 0.
    pub fn new(checkpoint: impl Into<PathBuf>, dataset: DatasetRoots, cache: impl Into<PathBuf>) -> Self {
        EvalPlan {
            checkpoint: checkpoint.into(),
            no_retrieval_checkpoint: None,
            variants: Vec::new(),
            emd_checkpoint: None,
            retrieval: None,
            dataset,
            categories: Category::ALL.to_vec(),
            cache: cache.into(),
            split_file: None,
            limit: None,
            views: 5,
            seed: 0,
            command: String::new(),
        }
    }

    /// Variant names must be new and distinct: a result row names its method by them.
    fn check_variant_names(&self) -> Result<()> {
        for (i, v) in self.variants.iter().enumerate() {
            if v.name.is_empty() || Method::NAMED.iter().any(|m| m.name() == v.name) {
                return Err(Error::InvalidArgument(format!(
                    "variant name {:?} is empty or names a built-in method (Ours, Rtrv, No Rtrv, random template, \
                     EMD-trained)",
                    v.name
                )));
            }
            if self.variants[..i].iter().any(|w| w.name == v.name) {
                return Err(Error::InvalidArgument(format!("two variants are named {:?}", v.name)));
            }
        }
        Ok(())
    }
}

/// A loaded run: the model, how it was trained and the step of its checkpoint.
struct Trained {
    model: DeformNet,
    config: DeformTrainConfig,
    step: u64,
}

impl Trained {
    fn load(run: &Path, device: &Device) -> Result<Self> {
        let (model, config, step) = load_trained(run, None, device)?;
        Ok(Trained { model, config, step })
    }
}

/// Every run a plan compares.
struct Runs {
    ours: Trained,
    no_retrieval: Option<Trained>,
    variants: Vec<Trained>,
    emd_trained: Option<Trained>,
}

impl Runs {
    /// Loads the runs; every compared model must read the same preprocessed images (one input
    /// size), and Table 3 needs a Chamfer-trained Ours beside an EMD-trained run.
    fn load(plan: &EvalPlan, device: &Device) -> Result<Self> {
        let ours = Trained::load(&plan.checkpoint, device)?;
        let size = ours.config.model.image_size();
        let other = |run: &Path| -> Result<Trained> {
            let t = Trained::load(run, device)?;
            if t.config.model.image_size() != size {
                return Err(Error::InvalidArgument(format!(
                    "{} takes {} px images, {} takes {size} px",
                    run.display(),
                    t.config.model.image_size(),
                    plan.checkpoint.display(),
                )));
            }
            Ok(t)
        };
        let no_retrieval = plan.no_retrieval_checkpoint.as_deref().map(other).transpose()?;
        let variants = plan.variants.iter().map(|v| other(&v.run)).collect::<Result<_>>()?;
        let emd_trained = plan.emd_checkpoint.as_deref().map(other).transpose()?;
        if let (Some(emd), Some(run)) = (&emd_trained, &plan.emd_checkpoint)
            && (emd.config.loss != PointLoss::EmdCorrespondence || ours.config.loss != PointLoss::Chamfer)
        {
            return Err(Error::InvalidArgument(format!(
                "Table 3 compares a Chamfer-trained run with an EMD-trained one: {} was trained with {:?}, {} with {:?}",
                plan.checkpoint.display(),
                ours.config.loss,
                run.display(),
                emd.config.loss
            )));
        }
        Ok(Runs { ours, no_retrieval, variants, emd_trained })
    }

    fn models<'a>(&'a self, plan: &EvalPlan, embedder: &'a Embedder, index: &'a RetrievalIndex) -> EvalModels<'a> {
        EvalModels {
            model: &self.ours.model,
            no_retrieval: self.no_retrieval.as_ref().map(|t| &t.model),
            variants: plan.variants.iter().zip(&self.variants).map(|(v, t)| (v.name.clone(), &t.model)).collect(),
            emd_trained: self.emd_trained.as_ref().map(|t| &t.model),
            embedder,
            index,
        }
    }
}

/// The retrieval run to evaluate with: the plan's, else the one Ours was trained with.
fn retrieval_run(plan: &EvalPlan, templates: &TemplateChoice) -> Result<PathBuf> {
    match (&plan.retrieval, templates) {
        (Some(r), _) => Ok(r.clone()),
        (None, TemplateChoice::Retrieval { index, .. }) => Ok(PathBuf::from(index)),
        (None, TemplateChoice::RandomSameCategory) => Err(Error::InvalidArgument(format!(
            "{} was trained without retrieval: give the retrieval run to evaluate with",
            plan.checkpoint.display()
        ))),
    }
}

/// What the run recorded about itself, besides the numbers.
struct Measured {
    retrieval: PathBuf,
    test_shapes: usize,
    images: usize,
    seconds: f64,
}

fn header(plan: &EvalPlan, runs: &Runs, measured: Measured) -> RunHeader {
    let dataset = plan.dataset.present().into_iter().map(|(name, root)| (name.to_string(), root.to_path_buf()));
    RunHeader {
        dataset: dataset.collect(),
        split: Subset::Test,
        test_shapes: measured.test_shapes,
        views_per_shape: plan.views,
        images: measured.images,
        checkpoint: plan.checkpoint.clone(),
        checkpoint_step: runs.ours.step,
        no_retrieval_checkpoint: plan.no_retrieval_checkpoint.clone(),
        no_retrieval_step: runs.no_retrieval.as_ref().map(|t| t.step),
        emd_checkpoint: plan.emd_checkpoint.clone(),
        emd_step: runs.emd_trained.as_ref().map(|t| t.step),
        variants: plan
            .variants
            .iter()
            .zip(&runs.variants)
            .map(|(v, t)| VariantRun { name: v.name.clone(), run: v.run.clone(), step: t.step })
            .collect(),
        retrieval: measured.retrieval,
        seconds: measured.seconds,
        command: plan.command.clone(),
    }
}

/// Runs the evaluation `plan` describes on `device`. `progress` also receives the warnings
/// met while reading the test images.
///
/// # Errors
/// A run, retrieval run, dataset or cache that cannot be read; runs that cannot be compared
/// (other input sizes, Table 3 without a Chamfer- and an EMD-trained run); bad variant names;
/// and what [`evaluate_reconstruction`] refuses.
pub fn run_evaluation(
    plan: &EvalPlan,
    device: &Device,
    progress: Arc<dyn Progress + Send + Sync>,
) -> Result<EvalReport> {
    plan.check_variant_names()?;
    let runs = Runs::load(plan, device)?;
    let retrieval = retrieval_run(plan, &runs.ours.config.templates)?;
    let index = RetrievalIndex::load(&retrieval)?;
    let embedder = Embedder::load(&retrieval, device)?;

    let (shapes, split) = scan_rendered(&plan.dataset, &plan.categories, plan.split_file.as_deref(), &*progress)?;
    let cache = ShapeCache::open(&plan.cache)?;
    let train = split.select(&shapes, Subset::Train);
    let test = spread(split.select(&shapes, Subset::Test), plan.limit.unwrap_or(usize::MAX));
    let (pool, _) = TemplatePool::cached(&train, &cache);
    let image = ImageConfig { size: runs.ours.config.model.image_size() as u32, ..ImageConfig::default() };
    let factory = |sampler: Box<dyn TemplateSampler>, seed: u64| -> Result<ShapeViewDataset> {
        let data = DatasetConfig { image, dense_targets: false, seed };
        let records: Vec<&ShapeRecord> = test.clone();
        Ok(ShapeViewDataset::new(&records, cache.clone(), pool.clone(), sampler, data, progress.clone())?.0)
    };
    let options = EvalOptions { rounds: plan.views, seed: plan.seed, ..EvalOptions::default() };
    let t = Instant::now();
    let results =
        evaluate_reconstruction(&runs.models(plan, &embedder, &index), &factory, &options, device, &*progress)?;
    let measured = Measured {
        retrieval,
        test_shapes: test.len(),
        images: results.items.len(),
        seconds: t.elapsed().as_secs_f64(),
    };
    EvalReport::new(header(plan, &runs, measured), results, cache.config().sparse_points, &shapes)
}
