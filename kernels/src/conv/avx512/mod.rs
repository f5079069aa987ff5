//! The kernels' blocks on 16-lane AVX-512 registers. On a core with full-width 512-bit FMA
//! units (AMD Zen 5, Intel server cores) one `vfmadd` here does the work of two 8-lane ones, and
//! the 32 registers hold twice the accumulators. Same sums, same order per output value, as the
//! 8-lane blocks, so results do not depend on the path taken.

use std::sync::atomic::{AtomicBool, Ordering};

mod forward;
mod input_grad;
mod weight_grad;

pub(super) use forward::forward_task;
pub(super) use input_grad::input_grad_slab;
pub(super) use weight_grad::weight_grad_item;

/// Off in tests that check the 8-lane path on a CPU that has AVX-512.
static ALLOWED: AtomicBool = AtomicBool::new(true);

/// Whether the kernels take the AVX-512 path: the CPU has it, `DEFORMNET_KERNELS` does not ask
/// for the 8-lane blocks ([`crate::dispatch`]) and tests have not turned it off.
pub(super) fn available() -> bool {
    ALLOWED.load(Ordering::Relaxed) && crate::dispatch::conv_kernels() == Some(crate::dispatch::InstructionSet::Avx512)
}

/// Turns the AVX-512 path off (or back on) for the whole process.
#[cfg(test)]
pub(super) fn allow(on: bool) {
    ALLOWED.store(on, Ordering::Relaxed);
}

/// 16 lanes of output channels.
const WIDE: usize = 16;

/// `WIDE` values of `s` from `at`.
#[inline(always)]
fn wide(s: &[f32], at: usize) -> &[f32; WIDE] {
    s[at..at + WIDE].try_into().expect("WIDE values")
}
