//! Which instruction set the kernels take: the best the CPU has, unless the environment
//! variable [`KERNELS_VAR`] (`DEFORMNET_KERNELS`) says otherwise.
//!
//! - unset, empty or `auto`: runtime dispatch, AVX-512 where the CPU has `avx512f`, else the
//!   8-lane blocks (compiled for AVX2 + FMA where the CPU has them);
//! - `avx2`: the 8-lane blocks even on an AVX-512 machine, so that one machine can report both
//!   paths (`DEFORMNET_KERNELS=avx2 cargo bench ...`).
//!
//! The variable is read once per process. An unknown value is an error from [`kernel_choice`]
//! (callers that can report errors check it at start-up); the kernels themselves, which have no
//! error channel, then warn once on stderr and dispatch as `auto`.

use std::fmt;
use std::sync::OnceLock;

/// The environment variable that picks the kernels' instruction set.
pub const KERNELS_VAR: &str = "DEFORMNET_KERNELS";

/// The instruction sets this crate has kernels (and a peak loop) for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum InstructionSet {
    /// 256-bit registers with fused multiply-add (8 f32 lanes).
    Avx2Fma,
    /// 512-bit registers (16 f32 lanes), `avx512f`.
    Avx512,
}

impl InstructionSet {
    /// Every instruction set, narrowest first.
    pub const ALL: [InstructionSet; 2] = [InstructionSet::Avx2Fma, InstructionSet::Avx512];

    /// f32 lanes of one register.
    pub fn lanes(self) -> usize {
        match self {
            InstructionSet::Avx2Fma => 8,
            InstructionSet::Avx512 => 16,
        }
    }

    /// Whether this CPU runs it.
    pub fn detected(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            match self {
                InstructionSet::Avx2Fma => {
                    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
                }
                InstructionSet::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    }

    /// Those this CPU runs, narrowest first.
    pub fn on_this_cpu() -> Vec<InstructionSet> {
        Self::ALL.into_iter().filter(|isa| isa.detected()).collect()
    }
}

impl fmt::Display for InstructionSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            InstructionSet::Avx2Fma => "AVX2+FMA",
            InstructionSet::Avx512 => "AVX-512",
        })
    }
}

/// What [`KERNELS_VAR`] asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KernelChoice {
    /// The widest the CPU has.
    Auto,
    /// The 8-lane (AVX2 + FMA) kernels, also where the CPU has AVX-512.
    Avx2,
}

impl KernelChoice {
    /// The accepted values, as [`kernel_choice_from`] parses them.
    pub const VALUES: [(&'static str, KernelChoice); 2] = [("auto", KernelChoice::Auto), ("avx2", KernelChoice::Avx2)];
}

/// A value of [`KERNELS_VAR`] that names no [`KernelChoice`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownKernelChoice {
    /// The value as given.
    pub value: String,
}

impl fmt::Display for UnknownKernelChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names: Vec<&str> = KernelChoice::VALUES.iter().map(|(name, _)| *name).collect();
        write!(
            f,
            "{KERNELS_VAR}={:?} is not a kernel choice: expected one of {} (or unset)",
            self.value,
            names.join(", ")
        )
    }
}

impl std::error::Error for UnknownKernelChoice {}

/// Parses a value of [`KERNELS_VAR`] (`None`: unset). Case and surrounding blanks are ignored;
/// empty means `auto`.
///
/// # Errors
/// [`UnknownKernelChoice`] for any other value, naming the accepted ones.
pub fn kernel_choice_from(var: Option<&str>) -> Result<KernelChoice, UnknownKernelChoice> {
    let Some(value) = var.map(str::trim).filter(|v| !v.is_empty()) else {
        return Ok(KernelChoice::Auto);
    };
    KernelChoice::VALUES
        .iter()
        .find(|(name, _)| name.eq_ignore_ascii_case(value))
        .map(|&(_, choice)| choice)
        .ok_or_else(|| UnknownKernelChoice { value: value.to_string() })
}

/// This process's [`KERNELS_VAR`], read once (a value that is not Unicode is unknown too).
///
/// # Errors
/// As [`kernel_choice_from`].
pub fn kernel_choice() -> Result<KernelChoice, UnknownKernelChoice> {
    static CHOICE: OnceLock<Result<KernelChoice, UnknownKernelChoice>> = OnceLock::new();
    CHOICE
        .get_or_init(|| match std::env::var(KERNELS_VAR) {
            Ok(value) => kernel_choice_from(Some(&value)),
            Err(std::env::VarError::NotPresent) => Ok(KernelChoice::Auto),
            Err(std::env::VarError::NotUnicode(value)) => {
                Err(UnknownKernelChoice { value: value.to_string_lossy().into_owned() })
            }
        })
        .clone()
}

/// Whether the variable lets the kernels take their AVX-512 blocks (the CPU must have them too).
pub(crate) fn wide_kernels_allowed() -> bool {
    static ALLOWED: OnceLock<bool> = OnceLock::new();
    *ALLOWED.get_or_init(|| match kernel_choice() {
        Ok(choice) => choice == KernelChoice::Auto,
        Err(e) => {
            // The kernels cannot return the error; callers that can check `kernel_choice` first.
            eprintln!("warning: {e}; the kernels dispatch as `auto`");
            true
        }
    })
}

/// The instruction set the convolution kernels run on in this process (`None`: the portable
/// blocks of a CPU without AVX2 + FMA).
pub fn conv_kernels() -> Option<InstructionSet> {
    if wide_kernels_allowed() && InstructionSet::Avx512.detected() {
        Some(InstructionSet::Avx512)
    } else {
        InstructionSet::Avx2Fma.detected().then_some(InstructionSet::Avx2Fma)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unset_empty_and_named_values_parse() {
        assert_eq!(kernel_choice_from(None), Ok(KernelChoice::Auto));
        assert_eq!(kernel_choice_from(Some("")), Ok(KernelChoice::Auto));
        assert_eq!(kernel_choice_from(Some("auto")), Ok(KernelChoice::Auto));
        assert_eq!(kernel_choice_from(Some(" AVX2 ")), Ok(KernelChoice::Avx2));
    }

    #[test]
    fn unknown_values_are_errors_listing_the_choices() {
        for value in ["avx512", "sse", "avx-2"] {
            let e = kernel_choice_from(Some(value)).unwrap_err();
            assert_eq!(e.value, value);
            let message = e.to_string();
            assert!(message.contains(KERNELS_VAR) && message.contains(&format!("{value:?}")), "{message}");
            assert!(message.contains("auto, avx2"), "{message}");
        }
    }
}
