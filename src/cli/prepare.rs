//! `deformnet prepare`: sample, voxelize and precompute FFD bases into the cache.

use std::path::PathBuf;

use super::GlobalArgs;
use super::progress::Bar;
use deformnet::data::cache::{ExistingFiles, PrepareConfig, ShapeCache, prepare_cache};
use deformnet::data::{Category, DatasetRoots, IndexOptions, ShapeIndex, ShapeNetVersion, summarize_skipped};

/// Where the dataset is; shared by the commands that read one.
#[derive(Debug, Clone, clap::Args)]
pub struct DatasetArgs {
    /// A folder written by `deformnet synth` (sets the three roots below).
    #[arg(long)]
    pub synthetic: Option<PathBuf>,
    /// ShapeNetCore root (holds the synset folders).
    #[arg(long)]
    pub shapenet: Option<PathBuf>,
    /// ShapeNetCore release of --shapenet: v1 (model.obj) or v2 (models/model_normalized.obj).
    #[arg(long, default_value = "v1")]
    pub shapenet_version: ShapeNetVersion,
    /// ShapeNetRendering root (3D-R2N2 renderings).
    #[arg(long)]
    pub renderings: Option<PathBuf>,
    /// ShapeNetVox32 root (3D-R2N2 binvox grids).
    #[arg(long)]
    pub voxels: Option<PathBuf>,
    /// Categories (names or synset ids, comma separated); default all five.
    #[arg(long, value_delimiter = ',')]
    pub categories: Vec<Category>,
}

impl DatasetArgs {
    pub fn roots(&self) -> DatasetRoots {
        let mut roots = self.synthetic.as_ref().map(DatasetRoots::synthetic).unwrap_or_default();
        if self.shapenet.is_some() {
            roots.shapenet = self.shapenet.clone();
            roots.shapenet_version = self.shapenet_version;
        }
        if self.renderings.is_some() {
            roots.renderings = self.renderings.clone();
        }
        if self.voxels.is_some() {
            roots.voxels = self.voxels.clone();
        }
        roots
    }

    pub fn categories(&self) -> Vec<Category> {
        if self.categories.is_empty() { Category::ALL.to_vec() } else { self.categories.clone() }
    }
}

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
