//! Choosing a burn [`Device`] at run time.
//!
//! Library code never names a backend type: it takes a `&Device`. The binary picks one
//! here, once, from `--backend`.

use std::fmt;
use std::str::FromStr;
use std::sync::{Mutex, OnceLock};

use burn::tensor::{Device, DeviceKind};

use crate::{Error, Result};

/// The backends this crate is built with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BackendKind {
    /// burn-ndarray (CPU). Deprecated upstream since burn 0.22, kept for reference numerics.
    NdArray,
    /// burn-flex, burn's pure-Rust CPU backend; the default.
    Flex,
    /// wgpu (Vulkan, Metal, DX12, or a software adapter such as lavapipe).
    Wgpu,
}

impl BackendKind {
    /// Every backend, in `--backend` listing order.
    pub const ALL: [BackendKind; 3] = [BackendKind::NdArray, BackendKind::Flex, BackendKind::Wgpu];

    /// The backend's `--backend` name.
    pub fn name(self) -> &'static str {
        match self {
            BackendKind::NdArray => "ndarray",
            BackendKind::Flex => "flex",
            BackendKind::Wgpu => "wgpu",
        }
    }
}

impl fmt::Display for BackendKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for BackendKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        BackendKind::ALL
            .into_iter()
            .find(|k| k.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| Error::InvalidArgument(format!("unknown backend {s:?}; expected ndarray, flex or wgpu")))
    }
}

/// What wgpu reports about one adapter.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AdapterInfo {
    /// The adapter's name.
    pub name: String,
    /// Driver name, e.g. `llvmpipe` for Mesa's lavapipe.
    pub driver: String,
    /// The driver's version or details.
    pub driver_info: String,
    /// `DiscreteGpu`, `IntegratedGpu`, `VirtualGpu`, `Cpu` or `Other`.
    pub device_type: String,
    /// Graphics API: `Vulkan`, `Metal`, `Dx12`, `Gl`.
    pub api: String,
}

impl AdapterInfo {
    /// True for CPU/software adapters (lavapipe, llvmpipe, WARP), which look like GPUs otherwise.
    pub fn is_software(&self) -> bool {
        self.device_type == "Cpu"
            || ["llvmpipe", "lavapipe", "swiftshader", "warp"]
                .iter()
                .any(|s| self.name.to_lowercase().contains(s) || self.driver.to_lowercase().contains(s))
    }
}

/// Every wgpu adapter on this machine, in wgpu's order. Empty when there is none.
pub fn wgpu_adapters() -> Vec<AdapterInfo> {
    use burn::tensor::wgpu::wgpu;
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let adapters = block_on(instance.enumerate_adapters(wgpu::Backends::all()));
    adapters
        .iter()
        .map(|a| {
            let i = a.get_info();
            AdapterInfo {
                name: i.name,
                driver: i.driver,
                driver_info: i.driver_info,
                device_type: format!("{:?}", i.device_type),
                api: format!("{:?}", i.backend),
            }
        })
        .collect()
}

/// Native wgpu futures resolve immediately; poll with a no-op waker rather than pull in an executor.
fn block_on<F: std::future::Future>(fut: F) -> F::Output {
    let mut fut = std::pin::pin!(fut);
    let mut cx = std::task::Context::from_waker(std::task::Waker::noop());
    loop {
        if let std::task::Poll::Ready(v) = fut.as_mut().poll(&mut cx) {
            return v;
        }
        std::thread::yield_now();
    }
}

/// The device for `kind`. `wgpu_index` picks the N-th adapter of [`wgpu_adapters`]
/// (default: wgpu's preferred one). Fails with a clear error when wgpu has no adapter.
pub fn device(kind: BackendKind, wgpu_index: Option<usize>) -> Result<Device> {
    match kind {
        #[allow(deprecated)]
        BackendKind::NdArray => Ok(Device::ndarray()),
        BackendKind::Flex => Ok(Device::flex()),
        BackendKind::Wgpu => wgpu_device(wgpu_index),
    }
}

/// `device` with autodiff enabled (itself when it already is): what a training loop computes on.
pub fn with_autodiff(device: &Device) -> Device {
    if device.is_autodiff() { device.clone() } else { device.clone().autodiff() }
}

/// Like [`device`], with autodiff enabled (for training and gradient checks).
pub fn autodiff_device(kind: BackendKind, wgpu_index: Option<usize>) -> Result<Device> {
    Ok(device(kind, wgpu_index)?.autodiff())
}

/// The wgpu devices made so far, by their `DeviceKind`: a selector can be initialised once per
/// process, and each enumeration wakes the drivers again (Mesa prints its warnings each time).
fn wgpu_cache() -> std::sync::MutexGuard<'static, Vec<(String, Device)>> {
    static INIT: OnceLock<Mutex<Vec<(String, Device)>>> = OnceLock::new();
    INIT.get_or_init(Default::default).lock().unwrap_or_else(|e| e.into_inner())
}

fn wgpu_device(index: Option<usize>) -> Result<Device> {
    let err = |message: String| Error::Backend { backend: "wgpu".into(), message };
    if index.is_none() {
        let key = format!("{:?}", DeviceKind::DefaultDevice);
        if let Some((_, d)) = wgpu_cache().iter().find(|(k, _)| *k == key) {
            return Ok(d.clone());
        }
    }
    let adapters = wgpu_adapters();
    if adapters.is_empty() {
        return Err(err(
            "no wgpu adapter found (no GPU driver; on Debian, `apt-get install mesa-vulkan-drivers` gives the lavapipe software adapter)".into(),
        ));
    }
    let kind = match index {
        None => DeviceKind::DefaultDevice,
        Some(i) => {
            let a = adapters.get(i).ok_or_else(|| {
                err(format!("adapter index {i} is out of range: {} adapter(s) found", adapters.len()))
            })?;
            let nth = adapters[..i].iter().filter(|b| b.device_type == a.device_type).count();
            match a.device_type.as_str() {
                "DiscreteGpu" => DeviceKind::DiscreteGpu(nth),
                "IntegratedGpu" => DeviceKind::IntegratedGpu(nth),
                "VirtualGpu" => DeviceKind::VirtualGpu(nth),
                "Cpu" => DeviceKind::Cpu,
                other => return Err(err(format!("adapter {i} has unsupported type {other}"))),
            }
        }
    };
    let key = format!("{kind:?}");
    let mut cache = wgpu_cache();
    if let Some((_, d)) = cache.iter().find(|(k, _)| *k == key) {
        return Ok(d.clone());
    }
    let d = Device::wgpu_options()
        .device_kind(kind)
        .init()
        .map_err(|e| err(format!("could not initialise adapter: {e}")))?;
    cache.push((key, d.clone()));
    Ok(d)
}

/// Pins glibc's allocator thresholds at the values a long training process reaches anyway, and
/// says what it did. Call it first thing in `main`, before other threads exist; the `deformnet`
/// binary and the benchmarks do, and a downstream app that trains or runs the network in a loop
/// should too.
///
/// glibc serves blocks above `M_MMAP_THRESHOLD` (128 KiB at start, raised by each free of an
/// mmapped block) with fresh `mmap`s and returns heap tops above `M_TRIM_THRESHOLD` to the
/// system, so until both have risen every multi-hundred-KiB tensor is page-faulted and zeroed
/// anew: the same FFD step measured 1.06 or 0.75 ms depending on what ran before it. Fixing them
/// at 64 MiB / 512 MiB gives the steady state from the first step. A no-op elsewhere than glibc.
pub fn pin_allocator_thresholds() -> &'static str {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        unsafe extern "C" {
            fn mallopt(param: i32, value: i32) -> i32;
        }
        const M_TRIM_THRESHOLD: i32 = -1;
        const M_MMAP_THRESHOLD: i32 = -3;
        // SAFETY: plain glibc calls with valid parameters.
        let ok = unsafe { mallopt(M_MMAP_THRESHOLD, 64 << 20) == 1 && mallopt(M_TRIM_THRESHOLD, 512 << 20) == 1 };
        if ok { "glibc, mmap threshold 64 MiB, trim threshold 512 MiB" } else { "glibc defaults (mallopt refused)" }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        "system allocator defaults"
    }
}

/// Seeds `device`'s generator and runs `init` (a module's initialization) with no other
/// seeded initialization in between: burn's generator is global per backend, so two threads
/// that seed and initialize at once would each draw from the other's stream. The training
/// loops initialize through this; do the same where a seeded initialization must be reproducible.
pub fn init_seeded<T>(device: &Device, seed: u64, init: impl FnOnce() -> T) -> T {
    static LOCK: Mutex<()> = Mutex::new(());
    let _guard = LOCK.lock().unwrap_or_else(|p| p.into_inner());
    device.seed(seed);
    init()
}

/// Threads rayon (and so the CPU backends) use.
pub fn cpu_threads() -> usize {
    rayon::current_num_threads()
}

/// The wgpu device for tests. `None` (after printing why) when there is no adapter, except
/// on CI (`CI=true`), where a missing adapter is a failure: CI installs lavapipe.
#[doc(hidden)]
pub fn test_wgpu_device() -> Option<Device> {
    match device(BackendKind::Wgpu, None) {
        Ok(d) => Some(d),
        Err(e) if std::env::var("CI").is_ok_and(|v| v == "true") => {
            panic!("CI=true but the wgpu backend is unavailable: {e}")
        }
        Err(e) => {
            eprintln!("skipped: wgpu test needs an adapter: {e}");
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_names() {
        assert_eq!("FLEX".parse::<BackendKind>().unwrap(), BackendKind::Flex);
        assert!("cuda".parse::<BackendKind>().is_err());
        let a = AdapterInfo {
            name: "llvmpipe (LLVM 15.0.6, 256 bits)".into(),
            driver: "llvmpipe".into(),
            driver_info: String::new(),
            device_type: "Cpu".into(),
            api: "Vulkan".into(),
        };
        assert!(a.is_software());
    }
}
