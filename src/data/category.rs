//! The five ShapeNet categories.

use std::fmt;
use std::str::FromStr;

use crate::{Error, Result};

/// The five ShapeNetCore categories DeformNet is trained on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Category {
    /// An airplane (synset 02691156).
    Airplane,
    /// A bench (synset 02828884).
    Bench,
    /// A car (synset 02958343).
    Car,
    /// A chair (synset 03001627).
    Chair,
    /// A sofa (synset 04256520).
    Sofa,
}

impl Category {
    /// All five categories; a category's `index` is its position here.
    pub const ALL: [Category; 5] =
        [Category::Airplane, Category::Bench, Category::Car, Category::Chair, Category::Sofa];

    /// The ShapeNet synset id, the folder name in every ShapeNet layout.
    pub fn synset(self) -> &'static str {
        match self {
            Category::Airplane => "02691156",
            Category::Bench => "02828884",
            Category::Car => "02958343",
            Category::Chair => "03001627",
            Category::Sofa => "04256520",
        }
    }

    /// The lowercase English name, like `airplane`.
    pub fn name(self) -> &'static str {
        match self {
            Category::Airplane => "airplane",
            Category::Bench => "bench",
            Category::Car => "car",
            Category::Chair => "chair",
            Category::Sofa => "sofa",
        }
    }

    /// Index in [`Category::ALL`], for labels.
    pub fn index(self) -> usize {
        Category::ALL.iter().position(|&c| c == self).expect("in ALL")
    }

    /// The category whose synset id is `synset`, if any.
    pub fn from_synset(synset: &str) -> Option<Category> {
        Category::ALL.into_iter().find(|c| c.synset() == synset)
    }
}

impl fmt::Display for Category {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Accepts a name (`chair`, `Chair`) or a synset id (`03001627`).
impl FromStr for Category {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Category::from_synset(s)
            .or_else(|| Category::ALL.into_iter().find(|c| c.name().eq_ignore_ascii_case(s)))
            .ok_or_else(|| {
                Error::InvalidArgument(format!(
                    "unknown category {s:?}; expected one of airplane, bench, car, chair, sofa or their synset ids"
                ))
            })
    }
}

/// Serialized as [`Category::name`], the form results files and manifests use.
impl serde::Serialize for Category {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        serializer.serialize_str(self.name())
    }
}

/// Read back from a name or a synset id, as [`FromStr`] accepts them.
impl<'de> serde::Deserialize<'de> for Category {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> std::result::Result<Self, D::Error> {
        let name = String::deserialize(deserializer)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_synsets_round_trip() {
        for c in Category::ALL {
            assert_eq!(c.synset().parse::<Category>().unwrap(), c);
            assert_eq!(c.name().to_uppercase().parse::<Category>().unwrap(), c);
        }
        assert!("table".parse::<Category>().is_err());
    }
}
