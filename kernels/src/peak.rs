//! The machine's peak f32 FMA rate: one register-resident loop of independent fused
//! multiply-adds per thread, per instruction set, the yardstick the network benches' achieved
//! GFLOP/s are put beside.
//!
//! Each loop keeps [`AVX2_ACCUMULATORS`] (or [`AVX512_ACCUMULATORS`]) registers in flight: an
//! FMA waits on the previous FMA into the same register only, so with at least latency x FMA
//! pipes independent chains (5 cycles x 2 pipes on AMD Zen 2 to 4, 4 x 2 on Intel server cores)
//! the pipes never idle. Every FMA counts as 2 flops per lane.

use std::hint::black_box;
use std::sync::Barrier;
use std::time::Instant;

use crate::dispatch::InstructionSet;

/// Independent 8-lane accumulators of the AVX2 loop (12 of the 16 ymm registers; `a` and `b`
/// take two more).
pub const AVX2_ACCUMULATORS: usize = 12;
/// Independent 16-lane accumulators of the AVX-512 loop (16 of the 32 zmm registers).
pub const AVX512_ACCUMULATORS: usize = 16;

/// Each step maps `acc` to `acc * A + B`, whose fixed point is 1: the values stay normal (no
/// denormal slow path) however long the loop runs, and after `n` steps `acc` is
/// `1 + (acc_0 - 1) A^n`, a closed form the tests check the loop against.
const A: f32 = 0.5;
const B: f32 = 1.0 - A;

/// One measurement of [`peak_fma`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeakFma {
    /// The instruction set the loop ran on.
    pub isa: InstructionSet,
    /// Threads that ran the loop at once (one per core when it is the core count).
    pub threads: usize,
    /// Flops per second over all threads, in units of 10^9.
    pub gflops: f64,
}

/// The FMA loop's flops per iteration on `isa`.
pub fn flops_per_iteration(isa: InstructionSet) -> u64 {
    let accumulators = match isa {
        InstructionSet::Avx2Fma => AVX2_ACCUMULATORS,
        InstructionSet::Avx512 => AVX512_ACCUMULATORS,
    };
    2 * (accumulators * isa.lanes()) as u64
}

/// Runs the loop for `iterations` on `threads` threads at once, `repeats` times, and returns the
/// best rate (the one least disturbed by other work). `None` when the CPU lacks `isa` or when
/// `threads`, `iterations` or `repeats` is 0.
pub fn peak_fma(isa: InstructionSet, threads: usize, iterations: u64, repeats: usize) -> Option<PeakFma> {
    if !isa.detected() || threads == 0 || iterations == 0 || repeats == 0 {
        return None;
    }
    let flops = (flops_per_iteration(isa) * iterations * threads as u64) as f64;
    let best = (0..repeats).map(|_| timed_run(isa, threads, iterations)).fold(f64::INFINITY, f64::min);
    Some(PeakFma { isa, threads, gflops: flops / best / 1e9 })
}

/// Seconds from the moment all threads are released to the moment the last one is done.
fn timed_run(isa: InstructionSet, threads: usize, iterations: u64) -> f64 {
    let start = Barrier::new(threads + 1);
    std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads)
            .map(|t| {
                let start = &start;
                scope.spawn(move || {
                    start.wait();
                    black_box(fma_chains(isa, black_box(iterations), t as f32))
                })
            })
            .collect();
        start.wait();
        let clock = Instant::now();
        for worker in workers {
            worker.join().expect("the FMA loop does not panic");
        }
        clock.elapsed().as_secs_f64()
    })
}

/// The sum of every accumulator's lanes after `iterations` steps from `acc_0 = seed + i` (the
/// `i`-th accumulator); 0 where the CPU lacks `isa`.
fn fma_chains(isa: InstructionSet, iterations: u64, seed: f32) -> f32 {
    if !isa.detected() {
        return 0.0;
    }
    #[cfg(target_arch = "x86_64")]
    {
        let (a, b) = (black_box(A), black_box(B));
        match isa {
            // SAFETY: `detected` confirmed the CPU has AVX2 and FMA.
            InstructionSet::Avx2Fma => unsafe { x86::chains_avx2(iterations, seed, a, b) },
            // SAFETY: `detected` confirmed the CPU has AVX-512F.
            InstructionSet::Avx512 => unsafe { x86::chains_avx512(iterations, seed, a, b) },
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = (iterations, seed);
        0.0
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    use super::{AVX2_ACCUMULATORS, AVX512_ACCUMULATORS};

    /// # Safety
    /// The CPU must have AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn chains_avx2(iterations: u64, seed: f32, a: f32, b: f32) -> f32 {
        let (va, vb) = (_mm256_set1_ps(a), _mm256_set1_ps(b));
        let mut acc: [__m256; AVX2_ACCUMULATORS] = std::array::from_fn(|i| _mm256_set1_ps(seed + i as f32));
        for _ in 0..iterations {
            for r in &mut acc {
                *r = _mm256_fmadd_ps(*r, va, vb);
            }
        }
        let mut lanes = [0.0f32; 8];
        let total = acc.iter().fold(_mm256_setzero_ps(), |s, &r| _mm256_add_ps(s, r));
        // SAFETY: `lanes` holds the 8 f32 an unaligned 256-bit store writes.
        unsafe { _mm256_storeu_ps(lanes.as_mut_ptr(), total) };
        lanes.iter().sum()
    }

    /// # Safety
    /// The CPU must have AVX-512F.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn chains_avx512(iterations: u64, seed: f32, a: f32, b: f32) -> f32 {
        let (va, vb) = (_mm512_set1_ps(a), _mm512_set1_ps(b));
        let mut acc: [__m512; AVX512_ACCUMULATORS] = std::array::from_fn(|i| _mm512_set1_ps(seed + i as f32));
        for _ in 0..iterations {
            for r in &mut acc {
                *r = _mm512_fmadd_ps(*r, va, vb);
            }
        }
        let total = acc.iter().fold(_mm512_setzero_ps(), |s, &r| _mm512_add_ps(s, r));
        _mm512_reduce_add_ps(total)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The loops against the closed form `1 + (acc_0 - 1) A^n` of `n` steps, summed over every
    /// accumulator and lane: the loop ran, `n` times, on every register.
    #[test]
    fn the_loops_compute_the_closed_form_of_their_steps() {
        for isa in InstructionSet::on_this_cpu() {
            let accumulators = flops_per_iteration(isa) as usize / (2 * isa.lanes());
            for (n, seed) in [(0u64, 0.0f32), (1, 3.0), (3, 2.0), (7, 0.5)] {
                let want: f64 = (0..accumulators)
                    .map(|i| isa.lanes() as f64 * (1.0 + (seed as f64 + i as f64 - 1.0) * (A as f64).powi(n as i32)))
                    .sum();
                let got = fma_chains(isa, n, seed) as f64;
                assert!((got - want).abs() <= 1e-5 * want.abs(), "{isa} n={n}: {got} vs {want}");
            }
        }
    }

    #[test]
    fn flop_counts_follow_registers_and_lanes() {
        // 12 ymm x 8 lanes and 16 zmm x 16 lanes, 2 flops per lane.
        assert_eq!(flops_per_iteration(InstructionSet::Avx2Fma), 2 * 12 * 8);
        assert_eq!(flops_per_iteration(InstructionSet::Avx512), 2 * 16 * 16);
    }

    #[test]
    fn absent_instruction_sets_and_empty_runs_give_none() {
        for isa in InstructionSet::ALL {
            assert_eq!(peak_fma(isa, 0, 10, 1), None);
            assert_eq!(peak_fma(isa, 1, 0, 1), None);
            if !isa.detected() {
                assert_eq!(peak_fma(isa, 1, 10, 1), None);
            }
        }
    }
}
