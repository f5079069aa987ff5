//! Shapes a job left out, and why.

use std::fmt;

use super::ShapeKey;

/// A shape (or a category folder) a job left out, and why. Jobs collect these instead of
/// failing, so one broken file in 22k does not stop a run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Skipped {
    /// The shape; `id` is empty when a whole category folder was skipped.
    pub key: ShapeKey,
    /// What went wrong, naming the file.
    pub reason: String,
}

impl Skipped {
    /// A skipped `key` with its `reason`.
    pub fn new(key: ShapeKey, reason: impl Into<String>) -> Self {
        Skipped { key, reason: reason.into() }
    }
}

impl fmt::Display for Skipped {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.key.id.is_empty() {
            write!(f, "{} ({}): {}", self.key.category, self.key.category.synset(), self.reason)
        } else {
            write!(f, "{} ({}): {}", self.key, self.key.category, self.reason)
        }
    }
}

/// Lines for a summary: at most `limit` entries, then a count of the rest.
pub fn summarize_skipped(skipped: &[Skipped], limit: usize) -> Vec<String> {
    let mut lines: Vec<String> = skipped.iter().take(limit).map(|s| s.to_string()).collect();
    if skipped.len() > limit {
        lines.push(format!("... and {} more", skipped.len() - limit));
    }
    lines
}
