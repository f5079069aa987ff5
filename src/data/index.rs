//! The index of the shapes found in the dataset roots.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::layout::ShapeNetVersion;
use super::{Category, DatasetRoots, RenderingSet, ShapeKey, Skipped};
use crate::geometry::{TriMesh, VoxelGrid};
use crate::progress::Progress;
use crate::{Error, Result};

/// What [`ShapeIndex::scan`] looks for and which parts a shape must have to be kept.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IndexOptions {
    /// Categories to scan (default: all five).
    pub categories: Vec<Category>,
    /// Skip shapes without a mesh file.
    pub require_mesh: bool,
    /// Skip shapes without a readable rendering folder (both text files valid).
    pub require_renderings: bool,
    /// Skip shapes without a binvox file.
    pub require_voxels: bool,
    /// Use only the first `n` views of each shape (1 to 24 in 3D-R2N2); `None` keeps all.
    pub max_views: Option<usize>,
}

impl Default for IndexOptions {
    /// All categories; a mesh is required, renderings and voxels are optional.
    fn default() -> Self {
        IndexOptions {
            categories: Category::ALL.to_vec(),
            require_mesh: true,
            require_renderings: false,
            require_voxels: false,
            max_views: None,
        }
    }
}

/// One shape found in the dataset roots, with the parts it has.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeRecord {
    /// The shape.
    pub key: ShapeKey,
    /// The mesh file (ShapeNetCore), if present.
    pub mesh: Option<PathBuf>,
    /// Which release `mesh` comes from, i.e. how it is rotated on load.
    pub mesh_version: ShapeNetVersion,
    /// The parsed rendering folder, if present and readable.
    pub renderings: Option<RenderingSet>,
    /// The binvox file (ShapeNetVox32), if present.
    pub voxels: Option<PathBuf>,
    /// Problems with optional parts that were left out (e.g. an unreadable `renderings.txt`).
    pub problems: Vec<String>,
}

impl ShapeRecord {
    /// Reads the mesh in the canonical (v1) frame.
    pub fn read_mesh(&self) -> Result<TriMesh> {
        let path =
            self.mesh.as_ref().ok_or_else(|| Error::InvalidArgument(format!("shape {} has no mesh file", self.key)))?;
        self.mesh_version.read_mesh(path)
    }

    /// Reads the binvox grid, if the shape has one.
    pub fn read_voxels(&self) -> Option<Result<VoxelGrid>> {
        self.voxels.as_ref().map(crate::io::read_binvox)
    }
}

/// The shapes of a dataset, sorted by category then id, and the ones left out.
#[derive(Debug, Clone, Default)]
pub struct ShapeIndex {
    records: Vec<ShapeRecord>,
    skipped: Vec<Skipped>,
}

impl ShapeIndex {
    /// Lists every shape of the requested categories in the roots that are set.
    ///
    /// A shape is any sub-folder of `<root>/<synset>/` in any root (names starting with `.`
    /// are ignored). A shape missing a required part, or whose required rendering text files
    /// are malformed, is skipped with its reason; so is a category whose folder is missing
    /// or empty (warned through `progress`). Errors only when the options cannot be met at
    /// all: no root set, a required part without its root, or a root that is not a folder.
    pub fn scan(roots: &DatasetRoots, options: &IndexOptions, progress: &dyn Progress) -> Result<ShapeIndex> {
        let present = roots.present();
        if present.is_empty() {
            return Err(Error::InvalidArgument(
                "no dataset root given (set a ShapeNetCore, ShapeNetRendering or ShapeNetVox32 folder)".into(),
            ));
        }
        let needs = [
            (options.require_mesh, &roots.shapenet, "meshes are required but no ShapeNetCore root is set"),
            (
                options.require_renderings,
                &roots.renderings,
                "renderings are required but no ShapeNetRendering root is set",
            ),
            (options.require_voxels, &roots.voxels, "voxels are required but no ShapeNetVox32 root is set"),
        ];
        for (required, root, message) in needs {
            if required && root.is_none() {
                return Err(Error::InvalidArgument(message.into()));
            }
        }
        if options.max_views == Some(0) {
            return Err(Error::InvalidArgument("max_views must be at least 1".into()));
        }
        for (name, root) in &present {
            if !root.is_dir() {
                return Err(Error::InvalidArgument(format!("{name} root {} is not a folder", root.display())));
            }
        }

        let mut skipped = Vec::new();
        let mut keys = Vec::new();
        for &category in &options.categories {
            let mut ids = BTreeSet::new();
            for (name, root) in &present {
                let dir = root.join(category.synset());
                match list_ids(&dir)? {
                    None => {
                        let reason = format!("{name}: no folder {}", dir.display());
                        progress.warn(&format!("{category}: {reason}"));
                        skipped.push(Skipped::new(ShapeKey::new(category, ""), reason));
                    }
                    Some(found) if found.is_empty() => {
                        let reason = format!("{name}: folder {} is empty", dir.display());
                        progress.warn(&format!("{category}: {reason}"));
                        skipped.push(Skipped::new(ShapeKey::new(category, ""), reason));
                    }
                    Some(found) => ids.extend(found),
                }
            }
            keys.extend(ids.into_iter().map(|id| ShapeKey::new(category, id)));
        }

        progress.start("index", keys.len() as u64);
        let results: Vec<std::result::Result<ShapeRecord, Skipped>> = keys
            .into_par_iter()
            .map(|key| {
                let r = record(roots, options, key);
                progress.advance(1);
                r
            })
            .collect();
        progress.finish();
        let mut records = Vec::with_capacity(results.len());
        for r in results {
            match r {
                Ok(rec) => records.push(rec),
                Err(s) => skipped.push(s),
            }
        }
        Ok(ShapeIndex { records, skipped })
    }

    /// Builds an index from records (sorted here), e.g. for tests or a filtered subset.
    pub fn from_records(mut records: Vec<ShapeRecord>, skipped: Vec<Skipped>) -> Self {
        records.sort_by(|a, b| a.key.cmp(&b.key));
        records.dedup_by(|a, b| a.key == b.key);
        ShapeIndex { records, skipped }
    }

    /// All kept shapes, sorted by category then id.
    pub fn records(&self) -> &[ShapeRecord] {
        &self.records
    }

    /// Shapes and category folders left out, with reasons.
    pub fn skipped(&self) -> &[Skipped] {
        &self.skipped
    }

    /// Number of kept shapes.
    pub fn len(&self) -> usize {
        self.records.len()
    }

    /// Whether no shape was kept.
    pub fn is_empty(&self) -> bool {
        self.records.is_empty()
    }

    /// The record of `key`, if kept.
    pub fn get(&self, key: &ShapeKey) -> Option<&ShapeRecord> {
        self.records.binary_search_by(|r| r.key.cmp(key)).ok().map(|i| &self.records[i])
    }

    /// The shapes of one category, sorted by id.
    pub fn category(&self, category: Category) -> &[ShapeRecord] {
        let start = self.records.partition_point(|r| r.key.category < category);
        let end = self.records.partition_point(|r| r.key.category <= category);
        &self.records[start..end]
    }

    /// Number of shapes per category, in [`Category::ALL`] order.
    pub fn counts(&self) -> [(Category, usize); 5] {
        Category::ALL.map(|c| (c, self.category(c).len()))
    }
}

/// The shape folder names in `dir`, sorted; `None` when `dir` does not exist.
fn list_ids(dir: &Path) -> Result<Option<Vec<String>>> {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(Error::io(dir, e)),
    };
    let mut ids = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let is_dir = entry.file_type().map_err(|e| Error::io(entry.path(), e))?.is_dir() || entry.path().is_dir(); // follows symlinks
        let name = entry.file_name();
        match name.to_str() {
            Some(n) if is_dir && !n.starts_with('.') => ids.push(n.to_string()),
            _ => {}
        }
    }
    ids.sort();
    Ok(Some(ids))
}

fn record(roots: &DatasetRoots, options: &IndexOptions, key: ShapeKey) -> std::result::Result<ShapeRecord, Skipped> {
    let mut problems = Vec::new();
    let mesh = match roots.mesh_path(&key) {
        Some(p) if p.is_file() => Some(p),
        Some(p) if options.require_mesh => return Err(Skipped::new(key, format!("no mesh file {}", p.display()))),
        Some(p) => {
            problems.push(format!("no mesh file {}", p.display()));
            None
        }
        None => None,
    };
    let voxels = match roots.voxel_path(&key) {
        Some(p) if p.is_file() => Some(p),
        Some(p) if options.require_voxels => return Err(Skipped::new(key, format!("no voxel file {}", p.display()))),
        Some(p) => {
            problems.push(format!("no voxel file {}", p.display()));
            None
        }
        None => None,
    };
    let renderings = match roots.rendering_dir(&key).map(RenderingSet::read) {
        Some(Ok(mut set)) => {
            if let Some(n) = options.max_views {
                set.truncate(n);
            }
            Some(set)
        }
        Some(Err(e)) if options.require_renderings => return Err(Skipped::new(key, e.to_string())),
        Some(Err(e)) => {
            problems.push(e.to_string());
            None
        }
        None => None,
    };
    Ok(ShapeRecord { key, mesh, mesh_version: roots.shapenet_version, renderings, voxels, problems })
}
