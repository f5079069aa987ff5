//! Train / val / test splits of the shapes.

use std::collections::HashMap;
use std::fmt;
use std::path::Path;
use std::str::FromStr;

use super::{Category, ShapeIndex, ShapeKey, ShapeRecord};
use crate::{Error, Result};

/// A part of a split.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Subset {
    /// The training shapes.
    Train,
    /// The validation shapes.
    Val,
    /// The test shapes.
    Test,
}

impl Subset {
    /// The lowercase name, like `train`.
    pub fn name(self) -> &'static str {
        match self {
            Subset::Train => "train",
            Subset::Val => "val",
            Subset::Test => "test",
        }
    }
}

impl fmt::Display for Subset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Subset {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "train" => Ok(Subset::Train),
            "val" | "valid" | "validation" => Ok(Subset::Val),
            "test" => Ok(Subset::Test),
            _ => Err(Error::InvalidArgument(format!("unknown subset {s:?}; expected train, val or test"))),
        }
    }
}

/// Serialized as [`Subset::name`].
impl serde::Serialize for Subset {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        serializer.serialize_str(self.name())
    }
}

/// Read back as [`FromStr`] accepts a subset.
impl<'de> serde::Deserialize<'de> for Subset {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> std::result::Result<Self, D::Error> {
        let name = String::deserialize(deserializer)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

/// The fraction of each category 3D-R2N2 trains on.
pub const R2N2_TRAIN_FRACTION: f64 = 0.8;

/// Which subset every shape belongs to.
///
/// Split file format (UTF-8 text, one shape per line, fields separated by white space):
/// ```text
/// # comments and blank lines are ignored
/// train 03001627 1a6f615e8b1b5ae4dbbc9440457e303e
/// test  chair    1a74a83fa6d24b3cacd67ce2c72c02e
/// ```
/// The fields are the subset (`train`, `val` or `test`), the category (synset id or name)
/// and the model id. A shape listed twice is an error; shapes not listed belong to no subset.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Split {
    subsets: HashMap<ShapeKey, Subset>,
}

impl Split {
    /// 3D-R2N2's convention, per category: ids sorted, the first `int(n * train_fraction)`
    /// train, the rest test (its `data_io.category_model_id_pair` with portions
    /// `[0, 0.8]` and `[0.8, 1]`). The index's records are already sorted by id.
    pub fn r2n2(index: &ShapeIndex, train_fraction: f64) -> Result<Split> {
        if !(0.0..=1.0).contains(&train_fraction) {
            return Err(Error::InvalidArgument(format!("train fraction must be in [0, 1], got {train_fraction}")));
        }
        let mut subsets = HashMap::new();
        for c in Category::ALL {
            let shapes = index.category(c);
            // As in Python: `int(num_models * 0.8)`, a float product truncated.
            let n_train = (shapes.len() as f64 * train_fraction) as usize;
            for (i, r) in shapes.iter().enumerate() {
                subsets.insert(r.key.clone(), if i < n_train { Subset::Train } else { Subset::Test });
            }
        }
        Ok(Split { subsets })
    }

    /// Reads a split file (format in the type's documentation).
    pub fn read(path: impl AsRef<Path>) -> Result<Split> {
        let mut subsets = HashMap::new();
        crate::io::read_table(path.as_ref(), 3, "`<subset> <category> <model id>`", |fields, bad| {
            let subset: Subset = fields[0].parse().map_err(|e: Error| bad(e.to_string()))?;
            let category: Category = fields[1].parse().map_err(|e: Error| bad(e.to_string()))?;
            let key = ShapeKey::new(category, fields[2]);
            if subsets.insert(key.clone(), subset).is_some() {
                return Err(bad(format!("shape {key} is listed twice")));
            }
            Ok(())
        })?;
        Ok(Split { subsets })
    }

    /// Writes the split in the file format, sorted by category and id, atomically.
    pub fn write(&self, path: impl AsRef<Path>) -> Result<()> {
        let mut rows: Vec<(&ShapeKey, Subset)> = self.subsets.iter().map(|(k, &s)| (k, s)).collect();
        rows.sort();
        let mut text = String::from("# deformnet split: <subset> <synset> <model id>\n");
        for (k, s) in rows {
            text.push_str(&format!("{s} {} {}\n", k.category.synset(), k.id));
        }
        crate::io::write_atomic_bytes(path, text.as_bytes())
    }

    /// The subset of `key`, if it has one.
    pub fn subset(&self, key: &ShapeKey) -> Option<Subset> {
        self.subsets.get(key).copied()
    }

    /// The index's records in `subset`, in index order.
    pub fn select<'a>(&self, index: &'a ShapeIndex, subset: Subset) -> Vec<&'a ShapeRecord> {
        index.records().iter().filter(|r| self.subset(&r.key) == Some(subset)).collect()
    }

    /// Number of shapes assigned to `subset`.
    pub fn count(&self, subset: Subset) -> usize {
        self.subsets.values().filter(|&&s| s == subset).count()
    }

    /// Number of shapes assigned to any subset.
    pub fn len(&self) -> usize {
        self.subsets.len()
    }

    /// Whether no shape is assigned.
    pub fn is_empty(&self) -> bool {
        self.subsets.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::bare_record as record;

    #[test]
    fn r2n2_split_sorts_ids_and_truncates_like_python() {
        // Ids given out of order; the split must sort them.
        let mut records = Vec::new();
        for i in [6, 0, 3, 5, 1, 4, 2] {
            records.push(record(Category::Chair, format!("c{i}")));
        }
        for i in (0..13).rev() {
            records.push(record(Category::Car, format!("k{i:02}")));
        }
        records.push(record(Category::Airplane, "only"));
        let index = ShapeIndex::from_records(records, vec![]);
        let split = Split::r2n2(&index, R2N2_TRAIN_FRACTION).unwrap();
        // Python: int(7 * 0.8) == 5, int(13 * 0.8) == 10, int(1 * 0.8) == 0.
        let train = |c| split.select(&index, Subset::Train).iter().filter(|r| r.key.category == c).count();
        assert_eq!(train(Category::Chair), 5);
        assert_eq!(train(Category::Car), 10);
        assert_eq!(train(Category::Airplane), 0);
        assert_eq!(split.count(Subset::Test), 2 + 3 + 1);
        // The first ids in sorted order train, the last ones test.
        for i in 0..7 {
            let want = if i < 5 { Subset::Train } else { Subset::Test };
            assert_eq!(split.subset(&ShapeKey::new(Category::Chair, format!("c{i}"))), Some(want), "c{i}");
        }
        assert_eq!(split.subset(&ShapeKey::new(Category::Car, "k09")), Some(Subset::Train));
        assert_eq!(split.subset(&ShapeKey::new(Category::Car, "k10")), Some(Subset::Test));
        assert!(Split::r2n2(&index, 1.5).is_err());
    }

    #[test]
    fn split_file_round_trip_and_errors() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("split.txt");
        std::fs::write(&p, "# header\n\ntrain 03001627 aaa\ntest chair bbb  # trailing comment\nval Sofa ccc\n")
            .unwrap();
        let split = Split::read(&p).unwrap();
        assert_eq!(split.len(), 3);
        assert_eq!(split.subset(&ShapeKey::new(Category::Chair, "aaa")), Some(Subset::Train));
        assert_eq!(split.subset(&ShapeKey::new(Category::Chair, "bbb")), Some(Subset::Test));
        assert_eq!(split.subset(&ShapeKey::new(Category::Sofa, "ccc")), Some(Subset::Val));
        let q = dir.path().join("again.txt");
        split.write(&q).unwrap();
        assert_eq!(Split::read(&q).unwrap(), split);

        for (text, needle) in [
            ("train 03001627\n", "line 1"),
            ("train chair a\ntrian chair b\n", "line 2"),
            ("train table a\n", "unknown category"),
            ("train chair a\ntest 03001627 a\n", "listed twice"),
        ] {
            std::fs::write(&p, text).unwrap();
            let e = Split::read(&p).unwrap_err().to_string();
            assert!(e.contains("split.txt") && e.contains(needle), "{text:?}: {e}");
        }
    }
}
