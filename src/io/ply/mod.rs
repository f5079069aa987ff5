//! PLY (ASCII and binary) through `ply-rs-bw`: a `vertex` element with `x y z` (float or
//! double) and optional `nx ny nz`, and a `face` element whose `vertex_indices` (or
//! `vertex_index`) lists are fan-triangulated. Other elements and properties are skipped.
//!
//! Element counts are checked both ways: data running out before a count is reached is
//! an error, and so is anything but whitespace after the last element (a count smaller
//! than the data).

mod read;
mod rows;
mod write;

pub use read::{read_ply_mesh, read_ply_points};
pub use write::{write_ply_mesh, write_ply_points};

/// The encoding [`write_ply_points`] and [`write_ply_mesh`] write (readers take any).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlyFormat {
    /// ASCII text.
    Ascii,
    /// Little-endian binary.
    BinaryLittleEndian,
}

#[cfg(test)]
mod tests;
