//! JSON files the crate writes and reads back: configs, run states, manifests.

use std::path::Path;

use serde::de::DeserializeOwned;

use crate::{Error, Result};

/// Reads `path` as JSON. `what` names the expected content for the error, with its article
/// ("a DeformNet bundle"): a file that does not parse is "not {what}: {reason}", naming the file.
pub fn read_json<T: DeserializeOwned>(path: impl AsRef<Path>, what: &str) -> Result<T> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    serde_json::from_slice(&bytes).map_err(|e| Error::format(path, format!("not {what}: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_json_and_names_the_file_in_errors() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.json");
        std::fs::write(&p, br#"{"a": [1, 2]}"#).unwrap();
        let v: serde_json::Value = read_json(&p, "a config").unwrap();
        assert_eq!(v["a"][1], 2);
        std::fs::write(&p, b"{\"a\": ").unwrap();
        let e = read_json::<serde_json::Value>(&p, "a config").unwrap_err().to_string();
        assert!(e.contains("c.json") && e.contains("not a config: EOF"), "{e}");
        let e = read_json::<serde_json::Value>(dir.path().join("gone.json"), "a config").unwrap_err().to_string();
        assert!(e.contains("gone.json"), "{e}");
    }
}
