//! Whitespace-separated text tables with `#` comments: split files, template pair lists.

use std::path::Path;

use crate::{Error, Result};

/// Calls `row` with the fields of every non-empty line of `path` (`#` starts a comment),
/// each checked to have `columns` fields (else an error quoting `usage`, the expected row).
/// `row` gets a maker of errors that name the file and the line.
pub fn read_table(
    path: &Path,
    columns: usize,
    usage: &str,
    mut row: impl FnMut(&[&str], &dyn Fn(String) -> Error) -> Result<()>,
) -> Result<()> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    for (n, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let bad = |m: String| Error::format(path, format!("line {}: {m}", n + 1));
        let fields: Vec<&str> = line.split_whitespace().collect();
        if fields.len() != columns {
            return Err(bad(format!("expected {usage}, got {} fields", fields.len())));
        }
        row(&fields, &bad)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn comments_blank_lines_and_counts() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.txt");
        std::fs::write(&path, "# header\n\na b  # note\n  c d\n").unwrap();
        let mut rows = Vec::new();
        read_table(&path, 2, "`<x> <y>`", |f, _| {
            rows.push(f.join(","));
            Ok(())
        })
        .unwrap();
        assert_eq!(rows, ["a,b", "c,d"]);

        std::fs::write(&path, "a b\na b c\n").unwrap();
        let err = read_table(&path, 2, "`<x> <y>`", |_, _| Ok(())).unwrap_err().to_string();
        assert!(err.contains("t.txt") && err.contains("line 2: expected `<x> <y>`, got 3 fields"), "{err}");

        let err = read_table(&path, 2, "`<x> <y>`", |_, bad| Err(bad("no".into()))).unwrap_err().to_string();
        assert!(err.ends_with("line 1: no"), "{err}");
        assert!(read_table(&dir.path().join("missing"), 2, "", |_, _| Ok(())).is_err());
    }
}
