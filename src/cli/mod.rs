//! Command-line front end. Only this module knows clap and the terminal.

mod args;
mod demo;
mod distance;
mod eval;
mod export;
mod file_tree;
mod fit;
mod geometry;
mod info;
mod model;
mod prepare;
mod progress;
mod reconstruct;
mod retrieval;
mod synth;
mod tensors;
mod train;

use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use deformnet::backend::{self, BackendKind};

/// Single-image 3D reconstruction by template retrieval and free-form deformation.
#[derive(Debug, Parser)]
#[command(name = "deformnet", version, about)]
pub struct Cli {
    #[command(flatten)]
    pub global: GlobalArgs,
    #[command(subcommand)]
    pub command: Command,
}

/// Options shared by every subcommand.
#[derive(Debug, Clone, clap::Args)]
pub struct GlobalArgs {
    /// Compute backend.
    #[arg(long, value_enum, default_value_t = BackendArg::Flex, global = true)]
    pub backend: BackendArg,
    /// wgpu adapter index, as listed by `deformnet info` (default: wgpu's preferred adapter).
    #[arg(long, global = true)]
    pub device: Option<usize>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BackendArg {
    /// burn-ndarray CPU backend (deprecated upstream; slow 3D convolutions).
    Ndarray,
    /// burn-flex, burn's pure-Rust CPU backend.
    Flex,
    /// wgpu (Vulkan and others).
    Wgpu,
}

impl From<BackendArg> for BackendKind {
    fn from(b: BackendArg) -> Self {
        match b {
            BackendArg::Ndarray => BackendKind::NdArray,
            BackendArg::Flex => BackendKind::Flex,
            BackendArg::Wgpu => BackendKind::Wgpu,
        }
    }
}

impl GlobalArgs {
    pub fn device(&self) -> deformnet::Result<burn::tensor::Device> {
        backend::device(self.backend.into(), self.device)
    }
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Show the backends built in, the wgpu adapters found and the thread count.
    Info(info::InfoArgs),
    /// Sample points uniformly (by area) on a mesh's surface.
    Sample(geometry::SampleArgs),
    /// Voxelize a mesh into a solid occupancy grid (.binvox).
    Voxelize(geometry::VoxelizeArgs),
    /// Normalize a mesh or point cloud (unit diagonal, unit cube or evaluation hemisphere).
    Normalize(geometry::NormalizeArgs),
    /// A point-set metric (Chamfer, EMD, approximate EMD, F-score) between two point files, as JSON.
    Distance(distance::DistanceArgs),
    /// The main job on the embedded default data: new synthetic shapes reconstructed from one image each with the shipped model, beside the retrieved templates.
    Demo(demo::DemoArgs),
    /// Fit the FFD lattice of one synthetic shape to another by gradient descent (no network).
    Fit(fit::FitArgs),
    /// Write the procedural five-category dataset in the ShapeNet / 3D-R2N2 layouts.
    Synth(synth::SynthArgs),
    /// Precompute surface samples, voxels and FFD bases of every shape into a cache folder.
    Prepare(prepare::PrepareArgs),
    /// Train DeformNet (image + template -> FFD offsets) with retrieved templates; resumable.
    Train(train::TrainArgs),
    /// The paper's Table 1 (Ours, Rtrv, No Rtrv: CD, EMD, F-scores) for a trained run, as results.json and report.md.
    Eval(eval::EvalArgs),
    /// Reconstruct 3D shapes from images with a model bundle (the shipped one by default).
    Reconstruct(reconstruct::ReconstructArgs),
    /// Install a model bundle for use from any folder, or show where the default model is found.
    Model(model::ModelArgs),
    /// Pack a trained run, its retrieval network and a template library into a model bundle.
    Export(export::ExportArgs),
    /// Train the retrieval embedding (Inception trunk, lifted structured loss) on rendered views.
    TrainRetrieval(retrieval::TrainRetrievalArgs),
    /// Embed the views of a split's shapes and write the retrieval index beside the checkpoint.
    Index(retrieval::IndexArgs),
    /// The top-k shapes for an image, as JSON.
    Retrieve(retrieval::RetrieveArgs),
    /// The retrieval figures: category accuracy (plain and other-look views), Chamfer of retrieved vs random templates, recall, speed.
    EvalRetrieval(retrieval::EvalRetrievalArgs),
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    // The kernels read DEFORMNET_KERNELS themselves and would only warn: refuse a bad value here.
    if let Err(e) = deformnet_kernels::dispatch::kernel_choice() {
        eprintln!("error: {e}");
        return ExitCode::from(2);
    }
    let result = match cli.command {
        Command::Info(a) => info::run(&cli.global, a),
        Command::Sample(a) => geometry::sample(&cli.global, a),
        Command::Voxelize(a) => geometry::voxelize(&cli.global, a),
        Command::Normalize(a) => geometry::normalize(&cli.global, a),
        Command::Distance(a) => distance::run(&cli.global, a),
        Command::Demo(a) => demo::run(&cli.global, a),
        Command::Fit(a) => fit::run(&cli.global, a),
        Command::Synth(a) => synth::run(&cli.global, a),
        Command::Prepare(a) => prepare::run(&cli.global, a),
        Command::Train(a) => train::run(&cli.global, a),
        Command::Eval(a) => eval::run(&cli.global, a),
        Command::Reconstruct(a) => reconstruct::run(&cli.global, a),
        Command::Model(a) => model::run(&cli.global, a),
        Command::Export(a) => export::run(&cli.global, a),
        Command::TrainRetrieval(a) => retrieval::train(&cli.global, a),
        Command::Index(a) => retrieval::index(&cli.global, a),
        Command::Retrieve(a) => retrieval::retrieve(&cli.global, a),
        Command::EvalRetrieval(a) => retrieval::eval(&cli.global, a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
