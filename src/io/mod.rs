//! File formats: OBJ, PLY, binvox, images and `.npy`. Every reader names the file in its errors.

mod atomic;

pub use atomic::{write_atomic, write_atomic_bytes};
