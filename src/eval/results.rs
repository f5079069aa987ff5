//! The typed rows of `results.json`: which method, table and category each number belongs to.
//! Each serializes as the string the file has always held ("Ours", "No Rtrv", "table1",
//! "chair", "mean"), so older results files read back into these types.

use std::fmt;

use serde::{Deserialize, Serialize};

use super::metrics::PointMetrics;
use crate::data::Category;

/// A compared reconstruction.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Method {
    /// The model on a template drawn from the image's 5 nearest shapes of the category.
    Ours,
    /// That template, undeformed.
    Rtrv,
    /// The model trained with random templates, on a random template of the category.
    NoRtrv,
    /// No Rtrv's random template, undeformed (the sensitivity figure's x axis).
    RandomTemplate,
    /// A model trained with the EMD loss, on Ours' templates (Table 3).
    EmdTrained,
    /// An ablation run on Ours' templates (Table 2), by the name its user gave it; never one
    /// of the names above.
    Variant(String),
}

impl Method {
    /// The methods with a name of their own (all but [`Method::Variant`]).
    pub const NAMED: [Method; 5] =
        [Method::Ours, Method::Rtrv, Method::NoRtrv, Method::RandomTemplate, Method::EmdTrained];

    /// The name results files and tables use.
    pub fn name(&self) -> &str {
        match self {
            Method::Ours => "Ours",
            Method::Rtrv => "Rtrv",
            Method::NoRtrv => "No Rtrv",
            Method::RandomTemplate => "random template",
            Method::EmdTrained => "EMD-trained",
            Method::Variant(name) => name,
        }
    }

    /// The method named `name`: one of [`Method::NAMED`], else a variant.
    pub fn from_name(name: &str) -> Method {
        Method::NAMED.into_iter().find(|m| m.name() == name).unwrap_or_else(|| Method::Variant(name.to_string()))
    }

    /// Whether its cloud is a template as it was drawn, not a model's output.
    pub fn is_undeformed_template(&self) -> bool {
        matches!(self, Method::Rtrv | Method::RandomTemplate)
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl Serialize for Method {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        serializer.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for Method {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> std::result::Result<Self, D::Error> {
        Ok(Method::from_name(&String::deserialize(deserializer)?))
    }
}

/// The paper's tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Table {
    /// Ours, Rtrv and No Rtrv.
    Table1,
    /// Ours against the ablation variants.
    Table2,
    /// Ours (Chamfer-trained) against the EMD-trained model.
    Table3,
}

impl Table {
    /// Its number in the paper (the report's "## Table N").
    pub fn number(self) -> u8 {
        match self {
            Table::Table1 => 1,
            Table::Table2 => 2,
            Table::Table3 => 3,
        }
    }
}

/// The category a table row covers: one of them, or the mean over the category rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum RowCategory {
    /// One category's images.
    Category(Category),
    /// The mean over the category rows.
    Mean,
}

impl RowCategory {
    /// The category's name, or `"mean"`.
    pub fn name(self) -> &'static str {
        match self {
            RowCategory::Category(c) => c.name(),
            RowCategory::Mean => "mean",
        }
    }
}

impl fmt::Display for RowCategory {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl Serialize for RowCategory {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        serializer.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for RowCategory {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> std::result::Result<Self, D::Error> {
        let name = String::deserialize(deserializer)?;
        if name == "mean" {
            return Ok(RowCategory::Mean);
        }
        name.parse().map(RowCategory::Category).map_err(serde::de::Error::custom)
    }
}

/// One image's reconstruction by one method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ItemResult {
    /// The method measured.
    pub method: Method,
    /// The target's category.
    pub category: Category,
    /// The target shape's id.
    pub target: String,
    /// The view's index among the target's renderings.
    pub view: usize,
    /// The template shape's id.
    pub template: String,
    /// Chamfer, EMD and F-scores of the method's cloud against the truth.
    #[serde(flatten)]
    pub metrics: PointMetrics,
}

/// Means over the images of one category (or over the category means) for one method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResultRow {
    /// The table the row belongs to.
    pub table: Table,
    /// The method measured.
    pub method: Method,
    /// The category covered, or the mean.
    pub category: RowCategory,
    /// Mean Chamfer distance (as `PointMetrics::cd`).
    pub cd: f64,
    /// Mean exact EMD.
    pub emd: f64,
    /// Mean F-score at 1% of the box diagonal.
    pub fscore_1: f64,
    /// Mean F-score at 2% of the box diagonal.
    pub fscore_2: f64,
    /// Distinct target shapes measured (summed over the categories for the mean row).
    pub n_shapes: usize,
    /// Images measured (summed over the categories for the mean row).
    pub n_images: usize,
}
