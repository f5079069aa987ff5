//! Parameter draws for the generators.

use std::ops::{Range, RangeInclusive};

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::params::{Chance, Palette};

/// The random draws of one shape, from a seeded ChaCha8 generator.
pub struct Dice {
    rng: ChaCha8Rng,
}

impl Dice {
    /// Draws from `rng`.
    pub fn new(rng: ChaCha8Rng) -> Dice {
        Dice { rng }
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.rng.random::<f32>()
    }

    /// Uniform in `r`.
    pub fn draw(&mut self, r: &Range<f32>) -> f32 {
        self.range(r.start, r.end)
    }

    /// Uniform integer in `r`.
    pub fn count(&mut self, r: &RangeInclusive<usize>) -> usize {
        self.int(*r.start(), *r.end())
    }

    /// Uniform integer in `lo..=hi`.
    pub fn int(&mut self, lo: usize, hi: usize) -> usize {
        self.rng.random_range(lo..=hi)
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: Chance) -> bool {
        self.rng.random::<f32>() < p.0
    }

    /// One of `options`, drawn with the given weights.
    pub fn pick<T: Copy>(&mut self, options: &[(T, f32)]) -> T {
        let total: f32 = options.iter().map(|o| o.1).sum();
        let mut x = self.range(0.0, total);
        for &(v, w) in options {
            if x < w {
                return v;
            }
            x -= w;
        }
        options[options.len() - 1].0
    }

    /// A colour from `palette`, each channel jittered.
    pub fn color(&mut self, palette: &Palette) -> [u8; 3] {
        let base = palette.colors[self.int(0, palette.colors.len() - 1)];
        let jitter = palette.jitter;
        base.map(|c| (c as f32 + self.range(-jitter, jitter)).round().clamp(0.0, 255.0) as u8)
    }
}
