//! Op benchmarks on every backend: `cargo bench --bench ops [-- FILTER]`.
//! Results and the reference figures beside them: benches/README.md.

#[path = "ops/timing.rs"]
mod timing;

#[path = "ops/emd.rs"]
mod emd;

fn main() {
    let filter = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let run = |name: &str| filter.as_deref().is_none_or(|f| name.contains(f));
    println!("{:<52} {:>10} {:>10} {:>10}", "case", "median ms", "min ms", "iters");
    emd::bench(&run);
}
