use image::RgbaImage;
use image::imageops::FilterType;
use rayon::prelude::*;

use crate::data::{ShapeKey, ShapeRecord, Skipped};
use crate::progress::Progress;
use crate::{Error, Result};

/// The rendered views of some shapes, decoded in memory (RGBA, so the background can change).
#[derive(Debug, Clone, Default)]
pub struct ViewSet {
    shapes: Vec<ShapeKey>,
    views: Vec<Vec<RgbaImage>>,
}

/// Which views of each shape [`ViewSet::load`] reads and how.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ViewSelection {
    /// Views `first..first + count` of `renderings.txt` (fewer if a shape has fewer).
    pub first: usize,
    /// Number of views per shape, at most.
    pub count: usize,
    /// Resize each view to this square side (RGBA, bilinear); `None` keeps the file's size.
    pub side: Option<u32>,
}

impl ViewSelection {
    /// Every view at the file's size.
    pub fn all() -> Self {
        ViewSelection { first: 0, count: usize::MAX, side: None }
    }
}

impl ViewSet {
    /// Shapes with their views; every shape needs one view or more.
    pub fn new(shapes: Vec<ShapeKey>, views: Vec<Vec<RgbaImage>>) -> Result<Self> {
        if shapes.len() != views.len() || views.iter().any(Vec::is_empty) {
            return Err(Error::InvalidArgument(format!(
                "a view set needs views for each of its {} shapes ({} lists given, none empty)",
                shapes.len(),
                views.len()
            )));
        }
        Ok(ViewSet { shapes, views })
    }

    /// Reads the selected views of each record with renderings; records without renderings
    /// or whose selected views all fail to decode are skipped (with the reason), and a view
    /// that fails alone is reported to `progress`.
    pub fn load(records: &[&ShapeRecord], selection: ViewSelection, progress: &dyn Progress) -> (Self, Vec<Skipped>) {
        progress.start("views", records.len() as u64);
        let loaded: Vec<std::result::Result<(ShapeKey, Vec<RgbaImage>), Skipped>> = records
            .par_iter()
            .map(|r| {
                let result = Self::load_one(r, selection, progress);
                progress.advance(1);
                result
            })
            .collect();
        progress.finish();
        let mut set = ViewSet::default();
        let mut skipped = Vec::new();
        for l in loaded {
            match l {
                Ok((k, v)) => {
                    set.shapes.push(k);
                    set.views.push(v);
                }
                Err(s) => skipped.push(s),
            }
        }
        (set, skipped)
    }

    fn load_one(
        r: &ShapeRecord,
        selection: ViewSelection,
        progress: &dyn Progress,
    ) -> std::result::Result<(ShapeKey, Vec<RgbaImage>), Skipped> {
        let skip = |why: String| Skipped::new(r.key.clone(), why);
        let renderings = r.renderings.as_ref().ok_or_else(|| skip("no renderings".into()))?;
        let end = selection.first.saturating_add(selection.count).min(renderings.len());
        let mut views = Vec::new();
        for v in selection.first..end {
            let Some(path) = renderings.image_path(v) else {
                continue;
            };
            match crate::io::load_image_rgba(&path) {
                Ok(im) => views.push(match selection.side {
                    Some(s) if im.dimensions() != (s, s) => image::imageops::resize(&im, s, s, FilterType::Triangle),
                    _ => im,
                }),
                Err(e) => progress.warn(&format!("skipped view: {e}")),
            }
        }
        if views.is_empty() {
            return Err(skip(format!("no readable view among {}..{end}", selection.first)));
        }
        Ok((r.key.clone(), views))
    }

    /// Number of shapes.
    pub fn len(&self) -> usize {
        self.shapes.len()
    }

    /// Whether the set holds no shape.
    pub fn is_empty(&self) -> bool {
        self.shapes.is_empty()
    }

    /// The shapes, in set order.
    pub fn shapes(&self) -> &[ShapeKey] {
        &self.shapes
    }

    /// The views of shape `shape` (its index in the set).
    pub fn views(&self, shape: usize) -> &[RgbaImage] {
        &self.views[shape]
    }

    /// Number of views over all shapes.
    pub fn view_count(&self) -> usize {
        self.views.iter().map(Vec::len).sum()
    }

    /// Views `range` of every shape (shapes left with none are dropped).
    pub fn select_views(&self, range: std::ops::Range<usize>) -> ViewSet {
        let mut out = ViewSet::default();
        for (k, v) in self.shapes.iter().zip(&self.views) {
            let v: Vec<RgbaImage> = v.iter().skip(range.start).take(range.len()).cloned().collect();
            if !v.is_empty() {
                out.shapes.push(k.clone());
                out.views.push(v);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::synth::{SynthConfig, write_synthetic};
    use crate::data::{Category, IndexOptions, ShapeIndex};
    use crate::progress::NoProgress;

    #[test]
    fn loads_the_selected_views_resized_and_skips_shapes_without_renderings() {
        let dir = tempfile::tempdir().unwrap();
        let config =
            SynthConfig { per_category: 2, views: 3, categories: vec![Category::Car], ..SynthConfig::default() };
        let summary = write_synthetic(dir.path(), &config, &NoProgress).unwrap();
        let options = IndexOptions { categories: vec![Category::Car], ..IndexOptions::default() };
        let index = ShapeIndex::scan(&summary.roots, &options, &NoProgress).unwrap();
        let mut records: Vec<&ShapeRecord> = index.records().iter().collect();
        let mut bare = records[0].clone();
        bare.key.id = "no-renderings".into();
        bare.renderings = None;
        records.push(&bare);
        let selection = ViewSelection { first: 1, count: 5, side: Some(40) };
        let (set, skipped) = ViewSet::load(&records, selection, &NoProgress);
        assert_eq!(set.len(), 2);
        assert_eq!(skipped.len(), 1);
        assert_eq!(set.view_count(), 4, "views 1 and 2 of each shape");
        assert!(set.views(0).iter().all(|v| v.dimensions() == (40, 40)));
        // The same view read whole, then resized the same way, is identical.
        let whole = crate::io::load_image_rgba(records[0].renderings.as_ref().unwrap().image_path(1).unwrap()).unwrap();
        assert_eq!(set.views(0)[0], image::imageops::resize(&whole, 40, 40, FilterType::Triangle));
        assert_eq!(set.select_views(1..2).view_count(), 2);
    }
}
