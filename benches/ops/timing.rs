//! A small timing loop: warm up, then report the median and minimum wall time.

use std::time::Instant;

/// Pins glibc's allocator thresholds at the values a training process reaches anyway.
///
/// glibc serves blocks above `M_MMAP_THRESHOLD` (128 KiB at start, raised by each free of
/// an mmapped block) with fresh `mmap`s and returns heap tops above `M_TRIM_THRESHOLD` to the
/// system, so a short loop over 200 KiB tensors page-faults and zeroes every buffer anew:
/// the same FFD step measured 1.06 or 0.75 ms depending on which cases ran before it. In a
/// training process the network's multi-MiB tensors have long raised both thresholds, so
/// the benchmarks fix them (64 MiB / 512 MiB) to measure that steady state, every case alike.
/// `DEFORMNET_BENCH_GLIBC_DEFAULTS=1` keeps glibc's defaults.
pub fn steady_state_allocator() -> &'static str {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        if std::env::var_os("DEFORMNET_BENCH_GLIBC_DEFAULTS").is_some() {
            return "glibc defaults";
        }
        unsafe extern "C" {
            fn mallopt(param: i32, value: i32) -> i32;
        }
        const M_TRIM_THRESHOLD: i32 = -1;
        const M_MMAP_THRESHOLD: i32 = -3;
        // SAFETY: plain glibc calls with valid parameters, before any other thread exists.
        let ok = unsafe { mallopt(M_MMAP_THRESHOLD, 64 << 20) == 1 && mallopt(M_TRIM_THRESHOLD, 512 << 20) == 1 };
        if ok { "glibc, mmap threshold 64 MiB, trim threshold 512 MiB" } else { "glibc defaults (mallopt refused)" }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        "system allocator defaults"
    }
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
