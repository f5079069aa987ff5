//! `deformnet prepare`: sample, voxelize and precompute FFD bases into the cache.

use std::path::PathBuf;

use super::GlobalArgs;
use super::args::DatasetArgs;
use super::progress::Bar;
use deformnet::data::cache::{ExistingFiles, PrepareConfig, ShapeCache, prepare_cache};
use deformnet::data::{IndexOptions, ShapeIndex, summarize_skipped};

#[derive(Debug, clap::Args)]
pub struct PrepareArgs {
    #[command(flatten)]
    pub dataset: DatasetArgs,
    /// Cache folder (one .npz per shape plus cache.json).
    #[arg(long)]
    pub cache: PathBuf,
    /// Surface samples per shape for training.
    #[arg(long, default_value_t = 1024)]
    pub points: usize,
    /// Dense surface samples per shape.
    #[arg(long, default_value_t = 16384)]
    pub dense_points: usize,
    /// Seed of the surface sampling.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Recompute every shape, and accept a cache built with other settings (it is rebuilt).
    #[arg(long)]
    pub force: bool,
}

pub fn run(_global: &GlobalArgs, args: PrepareArgs) -> deformnet::Result<()> {
    let roots = args.dataset.roots();
    let options = IndexOptions { categories: args.dataset.categories(), ..IndexOptions::default() };
    let bar = Bar::new();
    let index = ShapeIndex::scan(&roots, &options, &bar)?;
    if index.is_empty() {
        return Err(deformnet::Error::InvalidArgument(format!("no shapes with a mesh found in {:?}", roots.present())));
    }
    let config = PrepareConfig {
        sparse_points: args.points,
        dense_points: args.dense_points,
        seed: args.seed,
        ..PrepareConfig::default()
    };
    let existing = if args.force { ExistingFiles::Rebuild } else { ExistingFiles::Reuse };
    let cache = ShapeCache::create(&args.cache, &config, existing)
        .inspect_err(|_| eprintln!("hint: `--force` rebuilds the cache with these settings"))?;
    let start = std::time::Instant::now();
    let summary = prepare_cache(&index, &cache, existing, &bar)?;
    println!(
        "cache {}: {} prepared, {} already valid, {} skipped ({} voxelized from the mesh) in {:.1} s",
        args.cache.display(),
        summary.prepared,
        summary.reused,
        summary.skipped.len() + index.skipped().len(),
        summary.voxelized,
        start.elapsed().as_secs_f64()
    );
    let all: Vec<_> = index.skipped().iter().chain(&summary.skipped).cloned().collect();
    for line in summarize_skipped(&all, 20) {
        println!("  skipped {line}");
    }
    Ok(())
}
