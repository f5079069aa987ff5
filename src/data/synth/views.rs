//! Random viewpoints drawn like 3D-R2N2's tools/render_models.py.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::render::{R2N2_DISTANCE_SCALE, R2N2_FOV_DEG, ViewParams};

/// Azimuth range in degrees.
pub const AZIMUTH_RANGE: (f32, f32) = (0.0, 360.0);
/// Elevation range in degrees (3D-R2N2: `25 + 5 * rand`).
pub const ELEVATION_RANGE: (f32, f32) = (25.0, 30.0);
/// Range of the metadata's distance ratio; the camera distance is the ratio times
/// [`R2N2_DISTANCE_SCALE`]. 3D-R2N2 draws `0.65 + 0.3 * rand`, which crops the longest
/// objects (a bench seen side-on from 1.14); from ratio 0.69 (distance 1.2075) even the
/// bounding sphere of a unit-diagonal object, radius 0.5, fits in the 49.13-degree frame:
/// `0.5 / sin(49.13 / 2) = 1.2026`.
pub const DISTANCE_RATIO_RANGE: (f32, f32) = (0.69, 0.95);

/// `n` views from the seed: azimuth uniform in [0, 360), elevation in [25, 30), in-plane 0,
/// distance ratio in [0.69, 0.95) and the 3D-R2N2 lens.
pub fn sample_views(seed: u64, n: usize) -> Vec<ViewParams> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut uniform = |(lo, hi): (f32, f32)| lo + (hi - lo) * rng.random::<f32>();
    (0..n)
        .map(|_| {
            // rem_euclid: rounding can land a draw just below 360 on 360 itself.
            let azimuth_deg = uniform(AZIMUTH_RANGE).rem_euclid(360.0);
            let elevation_deg = uniform(ELEVATION_RANGE);
            let ratio = uniform(DISTANCE_RATIO_RANGE);
            ViewParams {
                azimuth_deg,
                elevation_deg,
                inplane_deg: 0.0,
                distance: ratio * R2N2_DISTANCE_SCALE,
                fov_deg: R2N2_FOV_DEG,
            }
        })
        .collect()
}
