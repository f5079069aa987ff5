//! The procedural five-category dataset: parametric shapes in the ShapeNetCore v1 frame.
//!
//! Every shape is up +Y, front +X, right side +Z, symmetric about z = 0 (the bilateral
//! symmetry plane), and normalised like ShapeNetCore v1: bounding box centred at the origin
//! with diagonal 1. Shapes are unions of closed parts (which may interpenetrate), a few
//! thousand faces at most, and depend only on `(category, seed)`. Each category's parameters
//! are one typed table beside its builder (`chair::CHAIR`, ...), shown in datasets/README.md.

mod airplane;
mod assembly;
mod bench;
mod car;
mod chair;
mod dataset;
mod dice;
mod params;
mod parts;
mod sofa;
mod views;

#[cfg(test)]
mod tests;

pub use dataset::{MAX_SYNTH_VIEWS, SYNTH_MANIFEST, SynthConfig, SynthSummary, synth_shape_id, write_synthetic};
pub use views::{AZIMUTH_RANGE, DISTANCE_RATIO_RANGE, ELEVATION_RANGE, sample_views};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::Category;
use crate::Result;
use crate::geometry::TriMesh;

/// A generated shape: the normalised mesh, the colour to render it in and a one-line
/// summary of its parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthShape {
    /// The normalised mesh.
    pub mesh: TriMesh,
    /// The colour to render it in, RGB.
    pub color: [u8; 3],
    /// A one-line summary of its parameters.
    pub description: String,
}

/// The markdown tables of `category`'s generator parameters (its typed table, field by
/// field), as datasets/README.md shows them.
pub fn parameter_tables(category: Category) -> String {
    match category {
        Category::Airplane => airplane::readme_table(),
        Category::Bench => bench::readme_table(),
        Category::Car => car::readme_table(),
        Category::Chair => chair::readme_table(),
        Category::Sofa => sofa::readme_table(),
    }
}

/// Generates shape `seed` of `category`. The same pair always gives the same mesh (each
/// category draws from its own ChaCha8 stream, so seeds are independent across categories).
pub fn generate(category: Category, seed: u64) -> Result<SynthShape> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(category.index() as u64 + 1);
    let mut dice = dice::Dice::new(rng);
    match category {
        Category::Airplane => airplane::build(&mut dice),
        Category::Bench => bench::build(&mut dice),
        Category::Car => car::build(&mut dice),
        Category::Chair => chair::build(&mut dice),
        Category::Sofa => sofa::build(&mut dice),
    }
}
