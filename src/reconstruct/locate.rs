//! Finding the model bundle to use wherever the program runs, and installing one for the user.
//!
//! The order: an explicit path (a command's `--model`), then the `DEFORMNET_MODEL` variable, then
//! the shipped bundle of the source tree the library was built from, then the user data folder
//! (`$XDG_DATA_HOME/deformnet/models/`, else `~/.local/share/deformnet/models/`) that
//! [`install_bundle`] fills. An explicit path or variable that holds no bundle is an error rather
//! than a silent fall-through: the user asked for that one.

use std::ffi::OsString;
use std::fmt;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::BUNDLE_CONFIG_FILE;
use crate::{Error, Result};

/// The variable that names a bundle when no `--model` is given.
pub const MODEL_ENV_VAR: &str = "DEFORMNET_MODEL";
/// The shipped bundle's folder name, under the source tree's `models/` and the user folder.
pub const SHIPPED_MODEL_NAME: &str = "synth-small";

/// The shipped bundle in the source tree this library was compiled from.
pub fn source_tree_bundle() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("models").join(SHIPPED_MODEL_NAME)
}

/// Where a candidate bundle came from, in lookup order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelSource {
    /// Given by the caller (`--model`).
    Explicit,
    /// The `DEFORMNET_MODEL` variable.
    EnvVar,
    /// The shipped bundle of the source tree the binary was built from.
    SourceTree,
    /// The user data folder that `deformnet model install` fills.
    UserData,
}

impl fmt::Display for ModelSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ModelSource::Explicit => "--model",
            ModelSource::EnvVar => MODEL_ENV_VAR,
            ModelSource::SourceTree => "the source tree's bundle",
            ModelSource::UserData => "the user data folder",
        })
    }
}

/// A place a bundle may be, and where that place came from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ModelCandidate {
    /// Where the path came from.
    pub source: ModelSource,
    /// A folder that may hold a bundle.
    pub path: PathBuf,
}

impl ModelCandidate {
    /// True when the folder holds a bundle's config (the rest is checked when it loads).
    pub fn holds_bundle(&self) -> bool {
        self.path.join(BUNDLE_CONFIG_FILE).is_file()
    }
}

/// The bundle found, and which rule found it.
pub type ModelLocation = ModelCandidate;

/// No bundle at any of the places looked at ([`Error::ModelNotFound`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelNotFound {
    /// Every place looked at, in order.
    pub tried: Vec<ModelCandidate>,
}

impl fmt::Display for ModelNotFound {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "no model bundle found; looked in:")?;
        for c in &self.tried {
            write!(f, "\n  {} ({}): no {BUNDLE_CONFIG_FILE}", c.path.display(), c.source)?;
        }
        write!(
            f,
            "\nfix: pass --model DIR (a `deformnet export` bundle), set {MODEL_ENV_VAR}=DIR, or run \
             `deformnet model install --from DIR` once"
        )
    }
}

/// The process environment the lookup reads, as values, so that tests need not change the
/// process's own variables.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ModelEnvironment {
    /// `DEFORMNET_MODEL`.
    pub model: Option<OsString>,
    /// `XDG_DATA_HOME`.
    pub xdg_data_home: Option<OsString>,
    /// `HOME`.
    pub home: Option<OsString>,
    /// The source tree's bundle ([`source_tree_bundle`]; `None` to leave it out).
    pub source_tree: Option<PathBuf>,
}

impl ModelEnvironment {
    /// This process's variables and the source tree the library was built from.
    pub fn from_process() -> Self {
        ModelEnvironment {
            model: std::env::var_os(MODEL_ENV_VAR),
            xdg_data_home: std::env::var_os("XDG_DATA_HOME"),
            home: std::env::var_os("HOME"),
            source_tree: Some(source_tree_bundle()),
        }
    }

    /// `deformnet/models` under the XDG data folder (an empty or relative `XDG_DATA_HOME` is
    /// ignored, as the XDG spec says), or `None` without one and without a home.
    pub fn user_models_dir(&self) -> Option<PathBuf> {
        let absolute = |v: &Option<OsString>| v.as_ref().map(PathBuf::from).filter(|p| p.is_absolute());
        let data = absolute(&self.xdg_data_home).or_else(|| absolute(&self.home).map(|h| h.join(".local/share")))?;
        Some(data.join("deformnet").join("models"))
    }

    /// The places [`locate_model`] looks at when nothing explicit is given, in order.
    pub fn default_candidates(&self) -> Vec<ModelCandidate> {
        let mut out = Vec::new();
        if let Some(v) = self.model.as_ref().filter(|v| !v.is_empty()) {
            out.push(ModelCandidate { source: ModelSource::EnvVar, path: PathBuf::from(v) });
        }
        if let Some(p) = &self.source_tree {
            out.push(ModelCandidate { source: ModelSource::SourceTree, path: p.clone() });
        }
        if let Some(dir) = self.user_models_dir() {
            out.push(ModelCandidate { source: ModelSource::UserData, path: dir.join(SHIPPED_MODEL_NAME) });
        }
        out
    }
}

/// The bundle to load: `explicit` when given (a folder, or the name of a bundle installed in the
/// user folder), else the first of [`ModelEnvironment::default_candidates`] that holds one. A
/// set `DEFORMNET_MODEL` is as binding as `explicit`.
///
/// # Errors
/// [`Error::ModelNotFound`] listing every place looked at.
pub fn locate_model(explicit: Option<&Path>, env: &ModelEnvironment) -> Result<ModelLocation> {
    let not_found = |tried: Vec<ModelCandidate>| Error::ModelNotFound(Box::new(ModelNotFound { tried }));
    if let Some(path) = explicit {
        let given = ModelCandidate { source: ModelSource::Explicit, path: path.to_path_buf() };
        if given.holds_bundle() {
            return Ok(given);
        }
        let installed = installed_name(path, env).map(|p| ModelCandidate { source: ModelSource::UserData, path: p });
        return match installed {
            Some(c) if c.holds_bundle() => Ok(c),
            Some(c) => Err(not_found(vec![given, c])),
            None => Err(not_found(vec![given])),
        };
    }
    let candidates = env.default_candidates();
    let env_var_set = candidates.first().is_some_and(|c| c.source == ModelSource::EnvVar);
    for (i, c) in candidates.iter().enumerate() {
        if c.holds_bundle() {
            return Ok(c.clone());
        }
        if i == 0 && env_var_set {
            return Err(not_found(vec![c.clone()]));
        }
    }
    Err(not_found(candidates))
}

/// `user folder/NAME` when `path` is a bare name (one component, no separator).
fn installed_name(path: &Path, env: &ModelEnvironment) -> Option<PathBuf> {
    let mut parts = path.components();
    let name = match (parts.next(), parts.next()) {
        (Some(std::path::Component::Normal(n)), None) => n,
        _ => return None,
    };
    Some(env.user_models_dir()?.join(name))
}

/// Copies the bundle `from` into `models_dir/name`, atomically: into a temporary folder beside
/// it, then renamed into place, so that a reader never sees half a bundle. An existing bundle of
/// that name is replaced only with `replace`. Returns the installed folder.
///
/// # Errors
/// `from` holding no bundle ([`Error::ModelNotFound`]), an existing install without `replace`
/// ([`Error::AlreadyExists`]), or the copy failing (naming the file).
pub fn install_bundle(from: &Path, models_dir: &Path, name: &str, replace: bool) -> Result<PathBuf> {
    let source = ModelCandidate { source: ModelSource::Explicit, path: from.to_path_buf() };
    if !source.holds_bundle() {
        return Err(Error::ModelNotFound(Box::new(ModelNotFound { tried: vec![source] })));
    }
    if name.is_empty() || Path::new(name).components().count() != 1 || name.starts_with('.') {
        return Err(Error::InvalidArgument(format!("{name:?} is not a plain folder name for an installed model")));
    }
    let target = models_dir.join(name);
    if target.exists() && !replace {
        return Err(Error::AlreadyExists { dir: target, what: "an installed model (pass --replace to overwrite it)" });
    }
    std::fs::create_dir_all(models_dir).map_err(|e| Error::io(models_dir, e))?;
    let staging = tempfile::Builder::new()
        .prefix(&format!(".{name}.installing-"))
        .tempdir_in(models_dir)
        .map_err(|e| Error::io(models_dir, e))?;
    copy_tree(from, staging.path())?;
    if target.exists() {
        // Move the old one aside first: a rename onto a non-empty folder fails.
        let old = tempfile::Builder::new()
            .prefix(&format!(".{name}.replaced-"))
            .tempdir_in(models_dir)
            .map_err(|e| Error::io(models_dir, e))?;
        let aside = old.path().join(name);
        std::fs::rename(&target, &aside).map_err(|e| Error::io(&target, e))?;
        if let Err(e) = std::fs::rename(staging.path(), &target) {
            // Put the old one back rather than leave none.
            let _ = std::fs::rename(&aside, &target);
            return Err(Error::io(&target, e));
        }
        drop(old);
    } else {
        std::fs::rename(staging.path(), &target).map_err(|e| Error::io(&target, e))?;
    }
    // The staging folder is the target now; nothing left for its guard to remove.
    let _ = staging.keep();
    Ok(target)
}

/// Copies the files and folders under `from` into the existing folder `to`.
fn copy_tree(from: &Path, to: &Path) -> Result<()> {
    for entry in std::fs::read_dir(from).map_err(|e| Error::io(from, e))? {
        let entry = entry.map_err(|e| Error::io(from, e))?;
        let (src, dst) = (entry.path(), to.join(entry.file_name()));
        if entry.file_type().map_err(|e| Error::io(&src, e))?.is_dir() {
            std::fs::create_dir(&dst).map_err(|e| Error::io(&dst, e))?;
            copy_tree(&src, &dst)?;
        } else {
            std::fs::copy(&src, &dst).map_err(|e| Error::io(&src, e))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bundle_in(dir: &Path) -> PathBuf {
        std::fs::create_dir_all(dir.join("templates")).unwrap();
        std::fs::write(dir.join(BUNDLE_CONFIG_FILE), "{}").unwrap();
        std::fs::write(dir.join("templates").join("t.txt"), "x").unwrap();
        dir.to_path_buf()
    }

    /// An environment with every place under `root`: env var, source tree, XDG data home.
    fn env_under(root: &Path, with_var: bool) -> ModelEnvironment {
        ModelEnvironment {
            model: with_var.then(|| root.join("from-var").into_os_string()),
            xdg_data_home: Some(root.join("xdg").into_os_string()),
            home: Some(root.join("home").into_os_string()),
            source_tree: Some(root.join("tree").join(SHIPPED_MODEL_NAME)),
        }
    }

    #[test]
    fn explicit_then_variable_then_source_tree_then_user_folder() {
        let root = tempfile::tempdir().unwrap();
        let r = root.path();
        let user = r.join("xdg/deformnet/models").join(SHIPPED_MODEL_NAME);
        bundle_in(&user);
        let found = |env: &ModelEnvironment, explicit: Option<&Path>| locate_model(explicit, env).unwrap();
        // Only the user folder holds one.
        let env = env_under(r, false);
        assert_eq!(found(&env, None), ModelCandidate { source: ModelSource::UserData, path: user.clone() });
        // The source tree comes before it.
        let tree = bundle_in(&r.join("tree").join(SHIPPED_MODEL_NAME));
        assert_eq!(found(&env, None), ModelCandidate { source: ModelSource::SourceTree, path: tree.clone() });
        // The variable before both.
        let var = bundle_in(&r.join("from-var"));
        let with_var = env_under(r, true);
        assert_eq!(found(&with_var, None), ModelCandidate { source: ModelSource::EnvVar, path: var });
        // An explicit path before everything.
        let given = bundle_in(&r.join("given"));
        assert_eq!(found(&with_var, Some(&given)).source, ModelSource::Explicit);
        // A bare name is an installed model.
        let named = bundle_in(&r.join("xdg/deformnet/models/chairs"));
        assert_eq!(
            found(&with_var, Some(Path::new("chairs"))),
            ModelCandidate { source: ModelSource::UserData, path: named }
        );
    }

    #[test]
    fn the_user_folder_follows_xdg_then_home() {
        let mut env = ModelEnvironment { home: Some("/h".into()), ..Default::default() };
        assert_eq!(env.user_models_dir(), Some(PathBuf::from("/h/.local/share/deformnet/models")));
        env.xdg_data_home = Some("relative/ignored".into());
        assert_eq!(env.user_models_dir(), Some(PathBuf::from("/h/.local/share/deformnet/models")));
        env.xdg_data_home = Some("/x".into());
        assert_eq!(env.user_models_dir(), Some(PathBuf::from("/x/deformnet/models")));
        assert_eq!(ModelEnvironment::default().user_models_dir(), None);
    }

    #[test]
    fn nothing_found_lists_every_place_and_the_fix() {
        let root = tempfile::tempdir().unwrap();
        let env = env_under(root.path(), false);
        let err = locate_model(None, &env).unwrap_err();
        let Error::ModelNotFound(e) = &err else { panic!("{err}") };
        let expected = [
            (ModelSource::SourceTree, root.path().join("tree").join(SHIPPED_MODEL_NAME)),
            (ModelSource::UserData, root.path().join("xdg/deformnet/models").join(SHIPPED_MODEL_NAME)),
        ];
        let tried: Vec<_> = e.tried.iter().map(|c| (c.source, c.path.clone())).collect();
        assert_eq!(tried, expected);
        let text = err.to_string();
        for (_, p) in &expected {
            assert!(text.contains(&p.display().to_string()), "{text}");
        }
        for fix in ["--model", MODEL_ENV_VAR, "deformnet model install"] {
            assert!(text.contains(fix), "{text}");
        }
    }

    /// A set variable that names no bundle is reported, not skipped for the source tree's.
    #[test]
    fn a_variable_naming_no_bundle_is_an_error() {
        let root = tempfile::tempdir().unwrap();
        bundle_in(&root.path().join("tree").join(SHIPPED_MODEL_NAME));
        let env = env_under(root.path(), true);
        let Err(Error::ModelNotFound(e)) = locate_model(None, &env) else { panic!("expected ModelNotFound") };
        assert_eq!(e.tried, vec![ModelCandidate { source: ModelSource::EnvVar, path: root.path().join("from-var") }]);
        let Err(Error::ModelNotFound(e)) = locate_model(Some(&root.path().join("nowhere")), &env) else {
            panic!("expected ModelNotFound")
        };
        assert_eq!(e.tried[0].source, ModelSource::Explicit);
    }

    #[test]
    fn install_copies_the_whole_bundle_and_replaces_only_when_asked() {
        let root = tempfile::tempdir().unwrap();
        let from = bundle_in(&root.path().join("b"));
        let models = root.path().join("models");
        let at = install_bundle(&from, &models, "m", false).unwrap();
        assert_eq!(at, models.join("m"));
        assert_eq!(std::fs::read_to_string(at.join("templates/t.txt")).unwrap(), "x");
        assert!(matches!(install_bundle(&from, &models, "m", false), Err(Error::AlreadyExists { .. })));
        std::fs::write(from.join("templates/t.txt"), "y").unwrap();
        install_bundle(&from, &models, "m", true).unwrap();
        assert_eq!(std::fs::read_to_string(at.join("templates/t.txt")).unwrap(), "y");
        // Nothing but the installed folder is left beside it.
        let left: Vec<_> = std::fs::read_dir(&models).unwrap().flatten().map(|e| e.file_name()).collect();
        assert_eq!(left, vec![std::ffi::OsString::from("m")]);
        assert!(matches!(install_bundle(&root.path().join("none"), &models, "n", false), Err(Error::ModelNotFound(_))));
        assert!(install_bundle(&from, &models, "../escape", false).is_err());
    }
}
