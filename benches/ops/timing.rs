//! A small timing loop: warm up, then report the median, minimum and maximum wall time; and the
//! case filter every bench binary takes.
//!
//! With `DEFORMNET_BENCH_JSON=FILE` every case is also appended to FILE as one JSON line
//! (`benches/run.sh` reads them to write the tables of `benches/README.md`).

use std::io::Write;
use std::time::Instant;

/// The steady-state allocator settings of a training process, for every case alike; see
/// [`deformnet::backend::pin_allocator_thresholds`]. `DEFORMNET_BENCH_GLIBC_DEFAULTS=1` keeps glibc's defaults.
pub fn steady_state_allocator() -> &'static str {
    if std::env::var_os("DEFORMNET_BENCH_GLIBC_DEFAULTS").is_some() {
        return "glibc defaults";
    }
    deformnet::backend::pin_allocator_thresholds()
}

/// The cases a bench binary's command line asks for: every argument that is not a flag (`cargo
/// bench` passes `--bench`) is a word the case name must contain, so `-- ours 32^3` picks the
/// cases whose names contain both. No word: every case.
pub struct Filter(Vec<String>);

impl Filter {
    pub fn from_args() -> Self {
        Filter(std::env::args().skip(1).filter(|a| !a.starts_with('-')).collect())
    }

    pub fn matches(&self, name: &str) -> bool {
        self.0.iter().all(|word| name.contains(word.as_str()))
    }
}

/// The column heads of [`time_case`]'s rows.
pub fn print_header() {
    println!("{:<52} {:>10} {:>10} {:>10}", "case", "median ms", "min ms", "samples");
}

/// Peak resident memory of this process so far (`VmHWM`), in MiB; `None` off Linux.
pub fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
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
    record(name, median, samples[0], samples[samples.len() - 1], samples.len());
    median
}

/// Appends the case to `DEFORMNET_BENCH_JSON` when it is set.
fn record(name: &str, median: f64, min: f64, max: f64, samples: usize) {
    let Some(path) = std::env::var_os("DEFORMNET_BENCH_JSON") else {
        return;
    };
    let line = serde_json::json!({
        "case": name,
        "median_ms": median,
        "min_ms": min,
        "max_ms": max,
        "samples": samples,
        "threads": deformnet::backend::cpu_threads(),
        "profile": if cfg!(debug_assertions) { "dev" } else { "release" },
        "peak_rss_mib": peak_rss_mib(),
        // The peak is the case's own only when the case ran in a process of its own (benches/net.rs).
        "own_process": std::env::var_os("DEFORMNET_BENCH_OWN_PROCESS").is_some(),
    });
    let written =
        std::fs::OpenOptions::new().create(true).append(true).open(&path).and_then(|mut f| writeln!(f, "{line}"));
    if let Err(e) = written {
        eprintln!("cannot append to {}: {e}", path.to_string_lossy());
    }
}
