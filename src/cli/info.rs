//! `deformnet info`.

use super::GlobalArgs;
use deformnet::backend::{self, BackendKind};

#[derive(Debug, clap::Args)]
pub struct InfoArgs {}

pub fn run(_global: &GlobalArgs, _args: InfoArgs) -> deformnet::Result<()> {
    println!("deformnet {}", env!("CARGO_PKG_VERSION"));
    let names: Vec<&str> = BackendKind::ALL.iter().map(|k| k.name()).collect();
    println!("backends built in: {} (default: flex)", names.join(", "));
    println!("cpu threads: {}", backend::cpu_threads());
    super::model::print_resolution();
    let adapters = backend::wgpu_adapters();
    if adapters.is_empty() {
        println!(
            "wgpu: no adapter found (install a Vulkan driver; on Debian `mesa-vulkan-drivers` gives the lavapipe CPU adapter)"
        );
    }
    for (i, a) in adapters.iter().enumerate() {
        let kind = if a.is_software() { "software/CPU adapter, slow" } else { "hardware" };
        println!(
            "wgpu adapter {i}: {} [{}; {} via {}; driver {} {}]",
            a.name, kind, a.device_type, a.api, a.driver, a.driver_info
        );
    }
    Ok(())
}
