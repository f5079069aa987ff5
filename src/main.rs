//! The `deformnet` command line.

mod cli;

fn main() -> std::process::ExitCode {
    // Before any thread starts: steady allocator behaviour for the training and inference loops.
    deformnet::backend::pin_allocator_thresholds();
    cli::main()
}
