//! Op benchmarks on every backend: `cargo bench --bench ops [-- FILTER]`.
//! Results and the reference figures beside them: benches/README.md.

#[path = "ops/chamfer.rs"]
mod chamfer;
#[path = "ops/emd.rs"]
mod emd;
#[path = "ops/ffd.rs"]
mod ffd;
#[path = "ops/timing.rs"]
mod timing;

fn main() {
    let filter = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let run = |name: &str| filter.as_deref().is_none_or(|f| name.contains(f));
    println!("{:<52} {:>10} {:>10} {:>10}", "case", "median ms", "min ms", "iters");
    ffd::bench(&run);
    chamfer::bench(&run);
    emd::bench(&run);
}
