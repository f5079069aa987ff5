//! `deformnet export`: a trained run as a model bundle that `reconstruct` and downstream apps load.

use std::path::PathBuf;

use clap::ValueEnum;
use deformnet::Result;
use deformnet::data::cache::ShapeCache;
use deformnet::reconstruct::{ExportSource, WeightsFormat, export_bundle};

use super::GlobalArgs;
use super::args::DatasetArgs;
use super::progress::Bar;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FormatArg {
    /// burn's own format (burn-store), loads on every backend.
    Burnpack,
    /// safetensors, readable outside burn (tensors named by module path).
    Safetensors,
}

#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    /// A `deformnet train` run.
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// Its checkpoint step (default: the best, else the newest).
    #[arg(long)]
    pub step: Option<u64>,
    /// The retrieval run (embedding network and the train index).
    #[arg(long)]
    pub retrieval: PathBuf,
    /// The dataset the templates are copied from.
    #[command(flatten)]
    pub dataset: DatasetArgs,
    /// The cache the model was trained with (its sampling settings go into the bundle).
    #[arg(long)]
    pub cache: PathBuf,
    /// Templates kept per category (the bundle's size grows with them).
    #[arg(long)]
    pub per_category: Option<usize>,
    #[arg(long, value_enum, default_value_t = FormatArg::Burnpack)]
    pub format: FormatArg,
    /// New bundle folder.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(_global: &GlobalArgs, a: ExportArgs) -> Result<()> {
    let cache = ShapeCache::open(&a.cache)?;
    let roots = a.dataset.roots();
    let source = ExportSource {
        run: &a.checkpoint,
        step: a.step,
        retrieval: &a.retrieval,
        dataset: &roots,
        prepare: cache.config(),
        per_category: a.per_category,
        weights: match a.format {
            FormatArg::Burnpack => WeightsFormat::Burnpack,
            FormatArg::Safetensors => WeightsFormat::Safetensors,
        },
    };
    let bar = Bar::new();
    let config = export_bundle(&source, &a.out, &bar)?;
    println!("wrote {} ({})", a.out.display(), config.provenance);
    Ok(())
}
