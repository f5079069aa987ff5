//! Shape keys (category and model id) and the stable hashes seeds are derived from.

use std::fmt;

use super::Category;

/// Identifies one shape: its category and its ShapeNet model id (the folder name).
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ShapeKey {
    /// The shape's category.
    pub category: Category,
    /// The ShapeNet model id (the shape's folder name).
    pub id: String,
}

impl ShapeKey {
    /// The key of model `id` in `category`.
    pub fn new(category: Category, id: impl Into<String>) -> Self {
        ShapeKey { category, id: id.into() }
    }

    /// A hash of `synset/id` that is the same on every platform and Rust version
    /// (std's `DefaultHasher` promises neither), so seeds derived from it reproduce.
    pub fn stable_hash(&self) -> u64 {
        let mut h = fnv1a(FNV_OFFSET, self.category.synset().as_bytes());
        h = fnv1a(h, b"/");
        fnv1a(h, self.id.as_bytes())
    }
}

/// `synset/id`, the relative folder of the shape in every ShapeNet layout.
impl fmt::Display for ShapeKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.category.synset(), self.id)
    }
}

pub(crate) const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// FNV-1a over `bytes`, continuing from `h` (start from [`FNV_OFFSET`]).
pub(crate) fn fnv1a(mut h: u64, bytes: &[u8]) -> u64 {
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// SplitMix64's finalizer: a bijective mix of 64 bits, used to combine seeds.
pub(crate) fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A seed derived from several parts; order matters.
pub(crate) fn derive_seed(parts: &[u64]) -> u64 {
    parts.iter().fold(0x5eed_u64, |acc, &p| mix64(acc ^ mix64(p)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_matches_published_vectors() {
        // Test vectors of the FNV-1a 64-bit hash (isthe.com/chongo/tech/comp/fnv).
        assert_eq!(fnv1a(FNV_OFFSET, b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(FNV_OFFSET, b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a(FNV_OFFSET, b"foobar"), 0x8594_4171_f739_67e8);
        let key = ShapeKey::new(Category::Chair, "abc");
        assert_eq!(key.stable_hash(), fnv1a(FNV_OFFSET, b"03001627/abc"));
    }

    #[test]
    fn splitmix_matches_reference_sequence() {
        // SplitMix64 seeded with 0 (Vigna's reference splitmix64.c): state += golden gamma,
        // then the finalizer; the first outputs are these.
        assert_eq!(mix64(0), 0xe220_a839_7b1d_cdaf);
        assert_eq!(mix64(0x9e37_79b9_7f4a_7c15), 0x6e78_9e6a_a1b9_65f4);
    }
}
