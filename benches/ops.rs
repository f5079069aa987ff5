//! Op benchmarks on every backend: `cargo bench --bench ops [-- WORD...]` (the cases whose names
//! contain every WORD).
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
    let allocator = timing::steady_state_allocator();
    let filter = timing::Filter::from_args();
    let run = |name: &str| filter.matches(name);
    println!("allocator: {allocator}");
    timing::print_header();
    // Every CPU case first: once a wgpu device exists, lavapipe's worker threads slow the
    // host code that follows (exact EMD measured 12.9 -> 24 ms at 1024 points after it).
    let cpu = |name: &str| run(name) && !name.contains("wgpu");
    let wgpu = |name: &str| run(name) && name.contains("wgpu");
    for pass in [&cpu as &dyn Fn(&str) -> bool, &wgpu] {
        ffd::bench(pass);
        chamfer::bench(pass);
        emd::bench(pass);
    }
}
