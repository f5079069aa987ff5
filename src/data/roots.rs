//! Where the parts of a dataset (meshes, renderings, voxels) live.

use std::path::{Path, PathBuf};

use super::ShapeKey;
use super::layout::{self, ShapeNetVersion};

/// Sub-folders of a dataset written by [`write_synthetic`](super::synth::write_synthetic)
/// (see datasets/LAYOUT.md).
pub const SYNTH_SHAPENET_DIR: &str = "ShapeNetCore.v1";
/// Sub-folder of the synthetic renderings.
pub const SYNTH_RENDERING_DIR: &str = "ShapeNetRendering";
/// Sub-folder of the synthetic binvox files.
pub const SYNTH_VOXEL_DIR: &str = "ShapeNetVox32";

/// Where the parts of a dataset live. Any part may be absent; what a job needs is checked
/// by the job ([`ShapeIndex::scan`](super::ShapeIndex::scan) with its [`IndexOptions`](super::IndexOptions)).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct DatasetRoots {
    /// A ShapeNetCore root (the folder holding the synset folders).
    pub shapenet: Option<PathBuf>,
    /// Which release `shapenet` is.
    pub shapenet_version: ShapeNetVersion,
    /// A ShapeNetRendering root (3D-R2N2's renderings).
    pub renderings: Option<PathBuf>,
    /// A ShapeNetVox32 root (3D-R2N2's 32^3 binvox grids).
    pub voxels: Option<PathBuf>,
}

impl DatasetRoots {
    /// The three roots of a dataset written by `deformnet synth --out dir`.
    pub fn synthetic(dir: impl AsRef<Path>) -> Self {
        let dir = dir.as_ref();
        DatasetRoots {
            shapenet: Some(dir.join(SYNTH_SHAPENET_DIR)),
            shapenet_version: ShapeNetVersion::V1,
            renderings: Some(dir.join(SYNTH_RENDERING_DIR)),
            voxels: Some(dir.join(SYNTH_VOXEL_DIR)),
        }
    }

    /// The mesh file of `key`, if a ShapeNetCore root is set.
    pub fn mesh_path(&self, key: &ShapeKey) -> Option<PathBuf> {
        self.shapenet.as_ref().map(|r| self.shapenet_version.mesh_path(r, key))
    }

    /// The rendering folder of `key`, if a ShapeNetRendering root is set.
    pub fn rendering_dir(&self, key: &ShapeKey) -> Option<PathBuf> {
        self.renderings.as_ref().map(|r| layout::rendering_dir(r, key))
    }

    /// The binvox file of `key`, if a ShapeNetVox32 root is set.
    pub fn voxel_path(&self, key: &ShapeKey) -> Option<PathBuf> {
        self.voxels.as_ref().map(|r| layout::voxel_path(r, key))
    }

    /// The roots that are set, with a name for messages.
    pub fn present(&self) -> Vec<(&'static str, &Path)> {
        let mut out = Vec::new();
        if let Some(r) = &self.shapenet {
            out.push(("ShapeNetCore", r.as_path()));
        }
        if let Some(r) = &self.renderings {
            out.push(("ShapeNetRendering", r.as_path()));
        }
        if let Some(r) = &self.voxels {
            out.push(("ShapeNetVox32", r.as_path()));
        }
        out
    }
}
