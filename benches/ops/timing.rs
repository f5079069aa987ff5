//! A small timing loop: warm up, then report the median and minimum wall time.

use std::time::Instant;

/// The steady-state allocator settings of a training process, for every case alike; see
/// [`deformnet::backend::pin_allocator_thresholds`]. `DEFORMNET_BENCH_GLIBC_DEFAULTS=1` keeps glibc's defaults.
pub fn steady_state_allocator() -> &'static str {
    if std::env::var_os("DEFORMNET_BENCH_GLIBC_DEFAULTS").is_some() {
        return "glibc defaults";
    }
    deformnet::backend::pin_allocator_thresholds()
}

/// Times `f` (after `warmup` untimed calls) until `iters` samples or `budget_s` seconds,
/// prints one row and returns the median in milliseconds.
pub fn time_case(name: &str, warmup: usize, iters: usize, budget_s: f64, mut f: impl FnMut()) -> f64 {
    for _ in 0..warmup {
        f();
    }
    let start = Instant::now();
    let mut samples = Vec::with_capacity(iters);
    while samples.len() < iters.max(1) {
        let t = Instant::now();
        f();
        samples.push(t.elapsed().as_secs_f64() * 1e3);
        if start.elapsed().as_secs_f64() > budget_s && samples.len() >= 3 {
            break;
        }
    }
    samples.sort_by(f64::total_cmp);
    let median = samples[samples.len() / 2];
    println!("{:<52} {:>10.3} {:>10.3} {:>10}", name, median, samples[0], samples.len());
    median
}
