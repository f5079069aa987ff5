//! `--model` for every command that loads a bundle, and `deformnet model install | where`.

use std::path::PathBuf;

use deformnet::reconstruct::{
    MODEL_ENV_VAR, ModelEnvironment, ModelLocation, SHIPPED_MODEL_NAME, install_bundle, locate_model,
    source_tree_bundle,
};
use deformnet::{Error, Result};

use super::GlobalArgs;

/// The model bundle a command loads. Flatten it into a command's arguments
/// (`#[command(flatten)] model: ModelArg`) and call [`ModelArg::locate`].
#[derive(Debug, Clone, clap::Args)]
pub struct ModelArg {
    /// A model bundle folder (`deformnet export`) or the name of an installed one. Default: $DEFORMNET_MODEL,
    /// else the source tree's models/synth-small, else the one `deformnet model install` put in the user data
    /// folder (`deformnet model where` shows which).
    #[arg(long, value_name = "DIR")]
    pub model: Option<PathBuf>,
}

impl ModelArg {
    /// The bundle to load, by the lookup order of [`locate_model`] over this process's environment.
    pub fn locate(&self) -> Result<ModelLocation> {
        locate_model(self.model.as_deref(), &ModelEnvironment::from_process())
    }
}

#[derive(Debug, clap::Args)]
pub struct ModelArgs {
    #[command(subcommand)]
    pub action: ModelAction,
}

#[derive(Debug, clap::Subcommand)]
pub enum ModelAction {
    /// Copy a bundle into the user data folder, where every command finds it from any folder.
    Install(InstallArgs),
    /// Show where the default model is looked for, in order, and which one is used.
    Where,
}

#[derive(Debug, clap::Args)]
pub struct InstallArgs {
    /// The bundle to install (default: the source tree's models/synth-small).
    #[arg(long, value_name = "DIR")]
    pub from: Option<PathBuf>,
    /// The installed folder's name; a name other than synth-small is picked with `--model NAME`.
    #[arg(long, default_value = SHIPPED_MODEL_NAME)]
    pub name: String,
    /// Replace an installed model of that name.
    #[arg(long)]
    pub replace: bool,
}

pub fn run(_global: &GlobalArgs, a: ModelArgs) -> Result<()> {
    match a.action {
        ModelAction::Install(i) => install(i),
        ModelAction::Where => {
            print_resolution();
            Ok(())
        }
    }
}

fn install(a: InstallArgs) -> Result<()> {
    let env = ModelEnvironment::from_process();
    let models = env.user_models_dir().ok_or_else(|| {
        Error::InvalidArgument("no user data folder: neither XDG_DATA_HOME nor HOME is set to an absolute path".into())
    })?;
    let from = a.from.unwrap_or_else(source_tree_bundle);
    let at = install_bundle(&from, &models, &a.name, a.replace)?;
    println!("installed {} as {}", from.display(), at.display());
    Ok(())
}

/// The lookup order, each place marked with whether it holds a bundle, and the one used.
pub fn print_resolution() {
    let env = ModelEnvironment::from_process();
    println!("model lookup (first that holds a bundle, unless --model is given):");
    if env.model.is_none() {
        println!("  {MODEL_ENV_VAR}: not set");
    }
    for c in env.default_candidates() {
        let mark = if c.holds_bundle() { "bundle" } else { "none" };
        println!("  {}: {} [{mark}]", c.source, c.path.display());
    }
    match locate_model(None, &env) {
        Ok(found) => println!("default model: {} (from {})", found.path.display(), found.source),
        Err(e) => println!("default model: none\n{e}"),
    }
}
