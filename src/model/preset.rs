//! A network config chosen by name (`small`, `paper`) or read from a JSON file: what the
//! command line's `--config small|paper|FILE` means, parsed once.

use std::path::{Path, PathBuf};
use std::str::FromStr;

use serde::de::DeserializeOwned;

use super::DeformNetConfig;
use super::embedding::EmbeddingNetConfig;
use crate::Result;

/// A network config with the crate's two named sizes.
pub trait NetworkPreset: DeserializeOwned + Sized {
    /// What the config is, with its article ("a DeformNet network config"), for errors.
    const WHAT: &'static str;
    /// The crate's small config (`small`).
    fn small() -> Self;
    /// The paper's config (`paper`).
    fn paper() -> Self;
    /// Checks the config's sizes.
    fn validate(&self) -> Result<()>;
}

impl NetworkPreset for DeformNetConfig {
    const WHAT: &'static str = "a DeformNet network config";
    fn small() -> Self {
        DeformNetConfig::small()
    }
    fn paper() -> Self {
        DeformNetConfig::paper()
    }
    fn validate(&self) -> Result<()> {
        DeformNetConfig::validate(self)
    }
}

impl NetworkPreset for EmbeddingNetConfig {
    const WHAT: &'static str = "an embedding network config";
    fn small() -> Self {
        EmbeddingNetConfig::small()
    }
    fn paper() -> Self {
        EmbeddingNetConfig::paper()
    }
    fn validate(&self) -> Result<()> {
        EmbeddingNetConfig::validate(self)
    }
}

/// `small`, `paper`, or the path of a JSON file holding a config.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum NetworkChoice {
    /// The crate's small config.
    Small,
    /// The paper's config.
    Paper,
    /// A JSON file holding a config.
    File(PathBuf),
}

impl FromStr for NetworkChoice {
    type Err = std::convert::Infallible;

    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        Ok(match s {
            "small" => NetworkChoice::Small,
            "paper" => NetworkChoice::Paper,
            file => NetworkChoice::File(PathBuf::from(file)),
        })
    }
}

impl NetworkChoice {
    /// The chosen config, validated.
    ///
    /// # Errors
    /// A file that cannot be read, is not such a config, or holds an invalid one (naming the file).
    pub fn resolve<C: NetworkPreset>(&self) -> Result<C> {
        match self {
            NetworkChoice::Small => Ok(C::small()),
            NetworkChoice::Paper => Ok(C::paper()),
            NetworkChoice::File(path) => read_preset(path),
        }
    }
}

fn read_preset<C: NetworkPreset>(path: &Path) -> Result<C> {
    let c: C = crate::io::read_json(path, C::WHAT)?;
    c.validate().map_err(|e| e.in_file(path))?;
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_pick_the_presets_and_anything_else_is_a_file() {
        assert_eq!("small".parse::<NetworkChoice>().unwrap(), NetworkChoice::Small);
        let small: DeformNetConfig = NetworkChoice::Small.resolve().unwrap();
        assert_eq!(small, DeformNetConfig::small());
        let paper: EmbeddingNetConfig = NetworkChoice::Paper.resolve().unwrap();
        assert_eq!(paper, EmbeddingNetConfig::paper());

        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("net.json");
        crate::io::write_json(&file, &DeformNetConfig::paper(), "a test config").unwrap();
        let choice: NetworkChoice = file.to_str().unwrap().parse().unwrap();
        assert_eq!(choice.resolve::<DeformNetConfig>().unwrap(), DeformNetConfig::paper());
        let e = choice.resolve::<EmbeddingNetConfig>().unwrap_err().to_string();
        assert!(e.contains("net.json") && e.contains("not an embedding network config"), "{e}");
        let gone = NetworkChoice::File(dir.path().join("gone.json")).resolve::<DeformNetConfig>().unwrap_err();
        assert!(gone.to_string().contains("gone.json"), "{gone}");
    }
}
