//! binvox voxel files (the format of ShapeNetVox32).
//!
//! A text header (`#binvox 1`, `dim D H W`, `translate tx ty tz`, `scale s`, `data`) is
//! followed by run-length pairs of bytes `(value, count)`. Voxels run in x-z-y order:
//! the voxel at `(x, y, z)` is number `x * W * H + z * W + y` (y fastest), with
//! `x < D`, `z < H`, `y < W`, as binvox writes them and binvox_rw.py reads them before
//! transposing to x-y-z. [`VoxelGrid`] stores `[ix, iy, iz]`, so its dims are `[D, W, H]`.

use std::path::Path;

use super::write_atomic_bytes;
use crate::geometry::{Vec3, VoxelGrid};
use crate::{Error, Result};

/// Reads a binvox file.
pub fn read_binvox(path: impl AsRef<Path>) -> Result<VoxelGrid> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    decode_binvox(&bytes, path)
}

/// Writes `grid` as binvox, atomically.
pub fn write_binvox(path: impl AsRef<Path>, grid: &VoxelGrid) -> Result<()> {
    write_atomic_bytes(path, &encode_binvox(grid))
}

/// Decodes binvox bytes held in memory; `path` only names the source in errors.
pub fn decode_binvox(bytes: &[u8], path: impl AsRef<Path>) -> Result<VoxelGrid> {
    let path = path.as_ref();
    let bad = |m: String| Error::format(path, m);
    let (header, data) = parse_header(bytes).map_err(bad)?;
    let [d, h, w] = header.dims;
    let total = d
        .checked_mul(h)
        .and_then(|n| n.checked_mul(w))
        .ok_or_else(|| bad(format!("binvox dims {d} x {h} x {w} overflow")))?;
    let raw = decode_runs(data, total).map_err(bad)?;
    let mut grid = VoxelGrid::new([d, w, h], header.translate, header.scale).map_err(|e| e.in_file(path))?;
    for x in 0..d {
        for z in 0..h {
            for y in 0..w {
                if raw[x * w * h + z * w + y] {
                    grid.set(x, y, z, true);
                }
            }
        }
    }
    Ok(grid)
}

/// The bytes of `grid` as a binvox file; runs are at most 255 long.
pub fn encode_binvox(grid: &VoxelGrid) -> Vec<u8> {
    let [nx, ny, nz] = grid.dims();
    let [tx, ty, tz] = grid.translate;
    // `{}` prints the shortest decimal that parses back to the same f32.
    let mut out =
        format!("#binvox 1\ndim {nx} {nz} {ny}\ntranslate {tx} {ty} {tz}\nscale {}\ndata\n", grid.scale).into_bytes();
    let mut run: Option<(bool, u8)> = None;
    for x in 0..nx {
        for z in 0..nz {
            for y in 0..ny {
                let v = grid.get(x, y, z);
                run = match run {
                    Some((rv, n)) if rv == v && n < 255 => Some((rv, n + 1)),
                    Some((rv, n)) => {
                        out.extend([rv as u8, n]);
                        Some((v, 1))
                    }
                    None => Some((v, 1)),
                };
            }
        }
    }
    if let Some((rv, n)) = run {
        out.extend([rv as u8, n]);
    }
    out
}

struct Header {
    dims: [usize; 3],
    translate: Vec3,
    scale: f32,
}

/// Splits off the header lines up to `data`; returns the header and the run bytes.
fn parse_header(bytes: &[u8]) -> std::result::Result<(Header, &[u8]), String> {
    let mut rest = bytes;
    let mut next_line = |what: &str| -> std::result::Result<String, String> {
        let end = rest
            .iter()
            .take(1024)
            .position(|&b| b == b'\n')
            .ok_or_else(|| format!("binvox header ends before {what}"))?;
        let line = String::from_utf8_lossy(&rest[..end]).trim().to_string();
        rest = &rest[end + 1..];
        Ok(line)
    };
    let first = next_line("the `#binvox` line")?;
    if !first.starts_with("#binvox") {
        return Err(format!("not a binvox file: it starts with `{}` instead of `#binvox`", first.escape_debug()));
    }
    let (mut dims, mut translate, mut scale) = (None, None, None);
    loop {
        let line = next_line("the `data` line")?;
        let mut words = line.split_whitespace();
        let key = words.next().unwrap_or("");
        let values: Vec<&str> = words.collect();
        match key {
            "data" => break,
            "dim" => dims = Some(numbers::<usize>(&values, 3, "dim")?),
            "translate" => translate = Some(numbers::<f32>(&values, 3, "translate")?),
            "scale" => scale = Some(numbers::<f32>(&values, 1, "scale")?[0]),
            "" => {}
            other => return Err(format!("unknown binvox header line `{}`", other.escape_debug())),
        }
    }
    let dims = dims.ok_or("binvox header has no `dim` line")?;
    let translate = translate.ok_or("binvox header has no `translate` line")?;
    let scale = scale.ok_or("binvox header has no `scale` line")?;
    let header =
        Header { dims: [dims[0], dims[1], dims[2]], translate: [translate[0], translate[1], translate[2]], scale };
    Ok((header, rest))
}

fn numbers<T: std::str::FromStr>(values: &[&str], n: usize, key: &str) -> std::result::Result<Vec<T>, String> {
    if values.len() != n {
        return Err(format!("binvox `{key}` needs {n} numbers, found {}", values.len()));
    }
    values
        .iter()
        .map(|v| v.parse::<T>().map_err(|_| format!("binvox `{key}`: `{}` is not a valid number", v.escape_debug())))
        .collect()
}

/// Expands `(value, count)` pairs into exactly `total` voxels, in file order.
fn decode_runs(data: &[u8], total: usize) -> std::result::Result<Vec<bool>, String> {
    if !data.len().is_multiple_of(2) {
        return Err(format!("binvox data has {} bytes, not whole (value, count) pairs (truncated?)", data.len()));
    }
    // Count first, so a header with huge dims cannot make us allocate before the data agrees.
    let mut filled = 0usize;
    for (i, pair) in data.chunks_exact(2).enumerate() {
        if pair[0] > 1 {
            return Err(format!("binvox run {i} has value {}; values must be 0 or 1", pair[0]));
        }
        filled += pair[1] as usize;
        if filled > total {
            return Err(format!("binvox runs cover more than the {total} voxels of the dims (run {i} overflows)"));
        }
    }
    if filled < total {
        return Err(format!("binvox runs cover {filled} of the {total} voxels of the dims (truncated?)"));
    }
    let mut out = Vec::with_capacity(total);
    for pair in data.chunks_exact(2) {
        out.extend(std::iter::repeat_n(pair[0] == 1, pair[1] as usize));
    }
    Ok(out)
}

#[cfg(test)]
#[path = "binvox_tests.rs"]
mod tests;
