//! One ShapeNetRendering (3D-R2N2) view folder: its PNGs and their camera metadata.

use std::path::{Path, PathBuf};

use super::layout::{RENDERING_METADATA_TXT, RENDERINGS_TXT};
use crate::render::ViewParams;
use crate::{Error, Result};

/// One shape's ShapeNetRendering folder: the image names from `renderings.txt` and, for
/// each, its camera from the same line of `rendering_metadata.txt`.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderingSet {
    dir: PathBuf,
    files: Vec<String>,
    views: Vec<ViewParams>,
}

impl RenderingSet {
    /// Reads `dir/renderings.txt` and `dir/rendering_metadata.txt`.
    ///
    /// `renderings.txt` lists one image file name per line (`00.png` ...); blank lines are
    /// ignored. `rendering_metadata.txt` has one line per listed image, in the same order:
    /// `azimuth elevation in_plane distance_ratio fov` (degrees; the camera is
    /// `distance_ratio * 1.75` from the origin, see [`ViewParams::from_r2n2_metadata_line`]).
    /// A bad line is an error naming the file and the line; the images themselves are not
    /// opened here.
    pub fn read(dir: impl AsRef<Path>) -> Result<Self> {
        let dir = dir.as_ref();
        let list_path = dir.join(RENDERINGS_TXT);
        let list = std::fs::read_to_string(&list_path).map_err(|e| Error::io(&list_path, e))?;
        let mut files = Vec::new();
        for (n, line) in list.lines().enumerate() {
            let name = line.trim();
            if name.is_empty() {
                continue;
            }
            if name.contains(['/', '\\']) || name == ".." || name == "." {
                return Err(Error::format(
                    &list_path,
                    format!("line {}: {name:?} is not a file name in the rendering folder", n + 1),
                ));
            }
            files.push(name.to_string());
        }
        if files.is_empty() {
            return Err(Error::format(&list_path, "lists no images"));
        }

        let meta_path = dir.join(RENDERING_METADATA_TXT);
        let meta = std::fs::read_to_string(&meta_path).map_err(|e| Error::io(&meta_path, e))?;
        let mut views = Vec::with_capacity(files.len());
        for (n, line) in meta.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let view = ViewParams::from_r2n2_metadata_line(line)
                .map_err(|e| Error::format(&meta_path, format!("line {}: {}", n + 1, bare_message(e))))?;
            views.push(view);
        }
        if views.len() != files.len() {
            return Err(Error::format(
                &meta_path,
                format!(
                    "has {} view lines but {} lists {} images; they must match line for line",
                    views.len(),
                    list_path.display(),
                    files.len()
                ),
            ));
        }
        Ok(RenderingSet { dir: dir.to_path_buf(), files, views })
    }

    /// Keeps only the first `n` views (`n >= 1`); fewer views are kept as they are.
    pub fn truncate(&mut self, n: usize) {
        let n = n.max(1);
        self.files.truncate(n);
        self.views.truncate(n);
    }

    /// The rendering folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Number of views, at least 1.
    pub fn len(&self) -> usize {
        self.files.len()
    }

    /// Always false: a set has at least one view.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Image file names, as listed in `renderings.txt`.
    pub fn files(&self) -> &[String] {
        &self.files
    }

    /// The camera of each view.
    pub fn views(&self) -> &[ViewParams] {
        &self.views
    }

    /// Path of view `i`'s image; `None` when `i` is out of range.
    pub fn image_path(&self, i: usize) -> Option<PathBuf> {
        self.files.get(i).map(|f| self.dir.join(f))
    }
}

/// The message of an error without its variant prefix, for re-wrapping with a file and line.
fn bare_message(e: Error) -> String {
    match e {
        Error::InvalidArgument(m) | Error::Geometry(m) => m,
        other => other.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn folder(list: &str, meta: &str) -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(RENDERINGS_TXT), list).unwrap();
        std::fs::write(dir.path().join(RENDERING_METADATA_TXT), meta).unwrap();
        dir
    }

    #[test]
    fn reads_names_and_views() {
        // Lines in the shape of 3D-R2N2's own metadata files.
        let dir = folder("00.png\n01.png\n\n", "290.834 25.4886 0 0.81614 25\n12.5 27 0 0.7 25\n");
        let set = RenderingSet::read(dir.path()).unwrap();
        assert_eq!(set.files(), ["00.png", "01.png"]);
        assert_eq!(set.image_path(1).unwrap(), dir.path().join("01.png"));
        assert!(set.image_path(2).is_none());
        let v = set.views()[0];
        assert_eq!((v.azimuth_deg, v.elevation_deg, v.inplane_deg), (290.834, 25.4886, 0.0));
        assert!((v.distance - 0.81614 * 1.75).abs() < 1e-6, "distance = ratio * 1.75");
        let mut one = set.clone();
        one.truncate(1);
        assert_eq!(one.len(), 1);
    }

    #[test]
    fn bad_files_name_file_and_line() {
        let dir = folder("00.png\n01.png\n", "10 25 0 0.8 25\n20 25 0.8 25\n");
        let e = RenderingSet::read(dir.path()).unwrap_err().to_string();
        assert!(e.contains(RENDERING_METADATA_TXT) && e.contains("line 2"), "{e}");

        let dir = folder("00.png\n01.png\n", "10 25 0 0.8 25\n");
        let e = RenderingSet::read(dir.path()).unwrap_err().to_string();
        assert!(e.contains("1 view lines") && e.contains("2 images"), "{e}");

        let dir = folder("", "10 25 0 0.8 25\n");
        assert!(RenderingSet::read(dir.path()).unwrap_err().to_string().contains("lists no images"));

        let dir = folder("../00.png\n", "10 25 0 0.8 25\n");
        assert!(RenderingSet::read(dir.path()).unwrap_err().to_string().contains("line 1"));

        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(RENDERING_METADATA_TXT), "10 25 0 0.8 25\n").unwrap();
        let e = RenderingSet::read(dir.path()).unwrap_err();
        assert!(matches!(e, Error::Io { .. }) && e.to_string().contains(RENDERINGS_TXT), "{e}");
    }
}
