//! Choosing the shapes a job works on: the rendered shapes of a dataset with their split, and
//! an even thinning of a record list for quick runs.

use std::path::Path;

use super::{Category, DatasetRoots, IndexOptions, R2N2_TRAIN_FRACTION, ShapeIndex, ShapeRecord, Split};
use crate::progress::Progress;
use crate::{Error, Result};

/// The shapes of `categories` under `roots` that have renderings (a mesh is not required),
/// and their split: `split_file` if given, else 3D-R2N2's first 80% of each category for training.
///
/// # Errors
/// No rendered shape found, or a split file that cannot be read.
pub fn scan_rendered(
    roots: &DatasetRoots,
    categories: &[Category],
    split_file: Option<&Path>,
    progress: &dyn Progress,
) -> Result<(ShapeIndex, Split)> {
    let options = IndexOptions {
        categories: categories.to_vec(),
        require_mesh: false,
        require_renderings: true,
        ..IndexOptions::default()
    };
    let index = ShapeIndex::scan(roots, &options, progress)?;
    if index.is_empty() {
        return Err(Error::InvalidArgument("no shapes with renderings found".into()));
    }
    let split = match split_file {
        Some(f) => Split::read(f)?,
        None => Split::r2n2(&index, R2N2_TRAIN_FRACTION)?,
    };
    Ok((index, split))
}

/// Every `n`-th record so that about `count` remain; on records sorted by category (as an
/// index's are) they spread over the categories.
pub fn spread(records: Vec<&ShapeRecord>, count: usize) -> Vec<&ShapeRecord> {
    let stride = records.len().div_ceil(count.max(1)).max(1);
    records.into_iter().step_by(stride).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(c: Category, id: usize) -> ShapeRecord {
        crate::testing::bare_record(c, format!("s{id:02}"))
    }

    /// 10 records thinned to 4 keep every third (ceil(10 / 4) = 3): indices 0, 3, 6, 9.
    #[test]
    fn spread_keeps_every_stride_th_record() {
        let records: Vec<ShapeRecord> =
            (0..10).map(|i| record(if i < 5 { Category::Car } else { Category::Sofa }, i)).collect();
        let refs: Vec<&ShapeRecord> = records.iter().collect();
        let kept: Vec<&str> = spread(refs.clone(), 4).iter().map(|r| r.key.id.as_str()).collect();
        assert_eq!(kept, ["s00", "s03", "s06", "s09"]);
        assert_eq!(spread(refs.clone(), usize::MAX).len(), 10);
        assert_eq!(spread(refs, 0).len(), 1);
    }
}
