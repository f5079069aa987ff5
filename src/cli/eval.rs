//! `deformnet eval`: the paper's Table 1 for a trained run on a dataset's test split, as
//! `results.json` and `report.md` ([`deformnet::eval::run_evaluation`] does the work).

use std::path::PathBuf;
use std::sync::Arc;

use deformnet::Result;
use deformnet::eval::{EvalPlan, NamedRun, ResultsFile, run_evaluation};

use super::GlobalArgs;
use super::args::DatasetArgs;
use super::progress::Bar;

#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// A `deformnet train` run (its best checkpoint, else its newest).
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// A run trained with `--no-retrieval`, for the No Rtrv column.
    #[arg(long)]
    pub no_retrieval_checkpoint: Option<PathBuf>,
    /// Ablation variants for Table 2, as NAME=RUN (e.g. "no skips=runs/noskip"), each on the same
    /// retrieved templates as the main run.
    #[arg(long, value_parser = parse_variant)]
    pub variant: Vec<NamedRun>,
    /// A run trained with `--loss emd`, for Table 3 (CD-trained vs EMD-trained), on the same
    /// retrieved templates as the main run.
    #[arg(long)]
    pub emd_checkpoint: Option<PathBuf>,
    /// The retrieval run (embedding and train index); default: the one the run was trained with.
    #[arg(long)]
    pub retrieval: Option<PathBuf>,
    #[command(flatten)]
    pub dataset: DatasetArgs,
    #[arg(long)]
    pub cache: PathBuf,
    #[arg(long)]
    pub split_file: Option<PathBuf>,
    /// Output folder for results.json and report.md.
    #[arg(long)]
    pub out: PathBuf,
    /// At most this many test shapes (spread over the categories), for quick runs.
    #[arg(long)]
    pub limit: Option<usize>,
    /// Views evaluated per test shape.
    #[arg(long, default_value_t = 5)]
    pub views: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

fn parse_variant(s: &str) -> std::result::Result<NamedRun, String> {
    let (name, run) = s.split_once('=').ok_or_else(|| format!("expected NAME=RUN, got {s:?}"))?;
    Ok(NamedRun { name: name.trim().to_string(), run: PathBuf::from(run) })
}

impl EvalArgs {
    fn plan(self) -> EvalPlan {
        EvalPlan {
            checkpoint: self.checkpoint,
            no_retrieval_checkpoint: self.no_retrieval_checkpoint,
            variants: self.variant,
            emd_checkpoint: self.emd_checkpoint,
            retrieval: self.retrieval,
            categories: self.dataset.categories(),
            dataset: self.dataset.roots(),
            cache: self.cache,
            split_file: self.split_file,
            limit: self.limit,
            views: self.views,
            seed: self.seed,
            command: std::env::args().collect::<Vec<_>>().join(" "),
        }
    }
}

pub fn run(global: &GlobalArgs, a: EvalArgs) -> Result<()> {
    let device = global.device()?;
    let out = a.out.clone();
    let report = run_evaluation(&a.plan(), &device, Arc::new(Bar::new()))?;
    let md = report.write(&out)?;
    println!("{md}");
    println!("wrote {} and report.md in {:.1} s", out.join(ResultsFile::FILE).display(), report.results.run.seconds);
    Ok(())
}
