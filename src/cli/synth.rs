//! `deformnet synth`: write the procedural dataset in the ShapeNet / 3D-R2N2 layouts.

use std::path::PathBuf;

use super::GlobalArgs;
use super::progress::Bar;
use deformnet::data::Category;
use deformnet::data::synth::{MAX_SYNTH_VIEWS, SynthConfig, write_synthetic};

#[derive(Debug, clap::Args)]
pub struct SynthArgs {
    /// Output folder; gets ShapeNetCore.v1/, ShapeNetRendering/, ShapeNetVox32/ and synth.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Shapes per category.
    #[arg(long, default_value_t = 20)]
    pub per_category: usize,
    /// Rendered views per shape (1 to 24).
    #[arg(long, default_value_t = MAX_SYNTH_VIEWS)]
    pub views: usize,
    /// Seed of shapes, views and ids; the same seed writes byte-identical files.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Categories (names or synset ids, comma separated); default all five.
    #[arg(long, value_delimiter = ',')]
    pub categories: Vec<Category>,
    /// Replace existing ShapeNetCore.v1/, ShapeNetRendering/ and ShapeNetVox32/ folders in --out.
    #[arg(long)]
    pub overwrite: bool,
}

pub fn run(_global: &GlobalArgs, args: SynthArgs) -> deformnet::Result<()> {
    let config = SynthConfig {
        per_category: args.per_category,
        views: args.views,
        seed: args.seed,
        categories: if args.categories.is_empty() { Category::ALL.to_vec() } else { args.categories },
        overwrite: args.overwrite,
        ..SynthConfig::default()
    };
    let start = std::time::Instant::now();
    let summary = write_synthetic(&args.out, &config, &Bar::new())?;
    println!(
        "wrote {} shapes and {} images to {} in {:.1} s",
        summary.shapes,
        summary.images,
        args.out.display(),
        start.elapsed().as_secs_f64()
    );
    for (name, root) in summary.roots.present() {
        println!("  {name}: {}", root.display());
    }
    Ok(())
}
