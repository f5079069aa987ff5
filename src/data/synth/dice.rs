//! Parameter draws for the generators.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

pub struct Dice {
    rng: ChaCha8Rng,
}

impl Dice {
    pub fn new(rng: ChaCha8Rng) -> Dice {
        Dice { rng }
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.rng.random::<f32>()
    }

    /// Uniform integer in `lo..=hi`.
    pub fn int(&mut self, lo: usize, hi: usize) -> usize {
        self.rng.random_range(lo..=hi)
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: f32) -> bool {
        self.rng.random::<f32>() < p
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

    /// A colour from `palette`, each channel jittered by up to `jitter`.
    pub fn color(&mut self, palette: &[[u8; 3]], jitter: f32) -> [u8; 3] {
        let base = palette[self.int(0, palette.len() - 1)];
        base.map(|c| (c as f32 + self.range(-jitter, jitter)).round().clamp(0.0, 255.0) as u8)
    }
}
