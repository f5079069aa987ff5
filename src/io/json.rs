//! JSON files the crate writes and reads back: configs, run states, manifests.

use std::path::Path;

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::{Error, Result};

/// Reads `path` as JSON. `what` names the expected content for the error, with its article
/// ("a DeformNet bundle"): a file that does not parse is "not {what}: {reason}", naming the file.
pub fn read_json<T: DeserializeOwned>(path: impl AsRef<Path>, what: &str) -> Result<T> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    serde_json::from_slice(&bytes).map_err(|e| Error::format(path, format!("not {what}: {e}")))
}

/// Writes `value` to `path` as pretty-printed JSON, atomically (a temporary file renamed into
/// place, so a reader never sees half a file). `what` names the content for a serialization error.
pub fn write_json<T: Serialize + ?Sized>(path: impl AsRef<Path>, value: &T, what: &'static str) -> Result<()> {
    let text = serde_json::to_vec_pretty(value).map_err(|e| Error::serialization(what, e))?;
    crate::io::write_atomic_bytes(path, &text)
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

    #[test]
    fn write_json_round_trips_and_refuses_what_json_cannot_hold() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("w.json");
        write_json(&p, &serde_json::json!({"b": [3, 4]}), "a test value").unwrap();
        let v: serde_json::Value = read_json(&p, "a config").unwrap();
        assert_eq!(v["b"][0], 3);
        let mut bad = std::collections::HashMap::new();
        bad.insert(vec![1u8], 2);
        let e = write_json(dir.path().join("x.json"), &bad, "a map").unwrap_err();
        assert!(matches!(e, Error::Serialization { what: "a map", .. }), "{e}");
        assert!(!dir.path().join("x.json").exists());
    }
}
