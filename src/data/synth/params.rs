//! The generators' parameter tables: one typed table per category, each field documented in
//! the units its builder uses, and rendered to the markdown tables of datasets/README.md (a
//! test checks that the README holds them as rendered here).
//!
//! A builder draws every parameter from its table, in a fixed order: the order of the draws,
//! not the order of the fields, fixes which shape a seed gives.

use std::fmt::Debug;
use std::ops::{Range, RangeInclusive};

/// The probability that an optional part or variant is built.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chance(pub f32);

/// The colours a category is painted in; each channel is jittered by up to `jitter`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Palette {
    /// The base colours, RGB.
    pub colors: &'static [[u8; 3]],
    /// Largest change of each channel, in 0-255 steps.
    pub jitter: f32,
}

/// One line of a rendered parameter table.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The field's path in its table, like `seat.width`.
    pub name: String,
    /// The field's value, formatted for the table.
    pub value: String,
    /// The field's doc comment.
    pub meaning: String,
}

/// Something that can be listed in a parameter table: a value (one row) or a table of them.
pub trait Param {
    /// Appends this parameter's rows, named `name` (a table prefixes its fields' names with it).
    fn rows(&self, name: &str, meaning: &str, out: &mut Vec<Row>);
}

/// The rows of a whole table.
pub fn rows_of(table: &impl Param) -> Vec<Row> {
    let mut out = Vec::new();
    table.rows("", "", &mut out);
    out
}

/// `prefix.field`, or `field` at the top.
pub fn field_name(prefix: &str, field: &str) -> String {
    if prefix.is_empty() { field.to_string() } else { format!("{prefix}.{field}") }
}

fn push(out: &mut Vec<Row>, name: &str, meaning: &str, value: String) {
    out.push(Row { name: name.to_string(), value, meaning: meaning.to_string() });
}

impl Param for Range<f32> {
    fn rows(&self, name: &str, meaning: &str, out: &mut Vec<Row>) {
        push(out, name, meaning, format!("{}..{}", self.start, self.end));
    }
}

impl Param for RangeInclusive<usize> {
    fn rows(&self, name: &str, meaning: &str, out: &mut Vec<Row>) {
        push(out, name, meaning, format!("{}..={}", self.start(), self.end()));
    }
}

impl Param for Chance {
    fn rows(&self, name: &str, meaning: &str, out: &mut Vec<Row>) {
        push(out, name, meaning, format!("p {}", self.0));
    }
}

impl Param for f32 {
    fn rows(&self, name: &str, meaning: &str, out: &mut Vec<Row>) {
        push(out, name, meaning, format!("{self}"));
    }
}

impl Param for usize {
    fn rows(&self, name: &str, meaning: &str, out: &mut Vec<Row>) {
        push(out, name, meaning, format!("{self}"));
    }
}

impl<T: Param> Param for Option<T> {
    fn rows(&self, name: &str, meaning: &str, out: &mut Vec<Row>) {
        match self {
            Some(v) => v.rows(name, meaning, out),
            None => push(out, name, meaning, "-".into()),
        }
    }
}

/// Weighted choices: `Option weight, ...`.
impl<T: Debug> Param for [(T, f32)] {
    fn rows(&self, name: &str, meaning: &str, out: &mut Vec<Row>) {
        let choices: Vec<String> = self.iter().map(|(v, w)| format!("{v:?} {w}")).collect();
        push(out, name, meaning, choices.join(", "));
    }
}

impl<T: Debug, const N: usize> Param for [(T, f32); N] {
    fn rows(&self, name: &str, meaning: &str, out: &mut Vec<Row>) {
        self.as_slice().rows(name, meaning, out)
    }
}

impl<T: Debug> Param for &'static [(T, f32)] {
    fn rows(&self, name: &str, meaning: &str, out: &mut Vec<Row>) {
        (**self).rows(name, meaning, out)
    }
}

impl Param for Palette {
    fn rows(&self, name: &str, meaning: &str, out: &mut Vec<Row>) {
        let colors: Vec<String> = self.colors.iter().map(|[r, g, b]| format!("#{r:02x}{g:02x}{b:02x}")).collect();
        push(out, name, meaning, format!("{} ± {}", colors.join(" "), self.jitter));
    }
}

/// Declares a parameter table: a struct whose fields are [`Param`]s, each with its doc
/// comment, and its [`Param`] impl listing the fields in order with their docs as meanings.
macro_rules! params {
    ($(#[$meta:meta])* pub struct $name:ident { $($(#[doc = $doc:literal])* pub $field:ident : $ty:ty,)* }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq)]
        pub struct $name {
            $($(#[doc = $doc])* pub $field: $ty,)*
        }

        impl $crate::data::synth::params::Param for $name {
            fn rows(&self, name: &str, _meaning: &str, out: &mut Vec<$crate::data::synth::params::Row>) {
                $($crate::data::synth::params::Param::rows(
                    &self.$field,
                    &$crate::data::synth::params::field_name(name, stringify!($field)),
                    concat!($($doc),*).trim(),
                    out,
                );)*
            }
        }
    };
}
pub(crate) use params;

/// A markdown table of `rows`: parameter, value, meaning.
pub fn list_table(rows: &[Row]) -> String {
    let mut md = String::from("| parameter | value | meaning |\n| --- | --- | --- |\n");
    for r in rows {
        md.push_str(&format!("| `{}` | {} | {} |\n", r.name, r.value, r.meaning));
    }
    md
}

/// A markdown table of the same table's values for several kinds, one column per kind
/// (`kinds`: the column heading and the rows of its table).
pub fn kind_table(kinds: &[(String, Vec<Row>)]) -> String {
    let mut md = String::from("| parameter |");
    for (kind, _) in kinds {
        md.push_str(&format!(" {kind} |"));
    }
    md.push_str(" meaning |\n|");
    md.push_str(&" --- |".repeat(kinds.len() + 2));
    md.push('\n');
    for (i, r) in kinds[0].1.iter().enumerate() {
        md.push_str(&format!("| `{}` |", r.name));
        for (_, rows) in kinds {
            md.push_str(&format!(" {} |", rows[i].value));
        }
        md.push_str(&format!(" {} |\n", r.meaning));
    }
    md
}
