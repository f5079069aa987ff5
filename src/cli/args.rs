//! Argument groups that several commands share.

use std::path::{Path, PathBuf};

use deformnet::Result;
use deformnet::data::{Category, DatasetRoots, ShapeIndex, ShapeNetVersion, Split, scan_rendered};
use deformnet::progress::Progress;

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

/// The dataset's shapes with renderings and the split ([`scan_rendered`]).
pub fn scan(dataset: &DatasetArgs, split_file: Option<&Path>, progress: &dyn Progress) -> Result<(ShapeIndex, Split)> {
    scan_rendered(&dataset.roots(), &dataset.categories(), split_file, progress)
}
