//! NumPy `.npy` arrays of `f32`, `f64` and `i64`, through `npyz`.

use std::io::Cursor;
use std::path::Path;

use npyz::{DType, TypeChar, WriterBuilder};

use super::write_atomic;
use crate::{Error, Result};

/// A dense array in C (row-major) order: `data.len() == shape.iter().product()`.
#[derive(Debug, Clone, PartialEq)]
pub struct NpyArray<T> {
    /// Extent of each axis.
    pub shape: Vec<usize>,
    /// The elements, row-major.
    pub data: Vec<T>,
}

/// The element types this module reads, with the NumPy dtype each one needs.
pub(super) trait Element: npyz::Deserialize + Copy {
    const TYPE_CHAR: TypeChar;
    const SIZE: u64;
    const NAME: &'static str;
    /// The little-endian dtype this module writes.
    const DTYPE: &'static str;
}

impl Element for f32 {
    const TYPE_CHAR: TypeChar = TypeChar::Float;
    const SIZE: u64 = 4;
    const NAME: &'static str = "float32 ('<f4')";
    const DTYPE: &'static str = "<f4";
}
impl Element for f64 {
    const TYPE_CHAR: TypeChar = TypeChar::Float;
    const SIZE: u64 = 8;
    const NAME: &'static str = "float64 ('<f8')";
    const DTYPE: &'static str = "<f8";
}
impl Element for i64 {
    const TYPE_CHAR: TypeChar = TypeChar::Int;
    const SIZE: u64 = 8;
    const NAME: &'static str = "int64 ('<i8')";
    const DTYPE: &'static str = "<i8";
}

/// Reads a `.npy` file of dtype float32 (either byte order).
pub fn read_npy_f32(path: impl AsRef<Path>) -> Result<NpyArray<f32>> {
    read_npy(path.as_ref())
}

/// Reads a `.npy` file of dtype float64.
pub fn read_npy_f64(path: impl AsRef<Path>) -> Result<NpyArray<f64>> {
    read_npy(path.as_ref())
}

/// Reads a `.npy` file of dtype int64.
pub fn read_npy_i64(path: impl AsRef<Path>) -> Result<NpyArray<i64>> {
    read_npy(path.as_ref())
}

fn read_npy<T: Element>(path: &Path) -> Result<NpyArray<T>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    decode_npy(&bytes).map_err(|m| Error::format(path, m))
}

/// Reads a float32 or float64 `.npy` file as `f32` (float64 rounded to nearest).
pub(super) fn read_npy_real(path: &Path) -> Result<NpyArray<f32>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let is_f64 = npyz::NpyHeader::from_reader(bytes.as_slice())
        .is_ok_and(|h| matches!(h.dtype(), DType::Plain(t) if t.type_char() == TypeChar::Float && t.size_field() == 8));
    let array = if is_f64 {
        let a = decode_npy::<f64>(&bytes).map_err(|m| Error::format(path, m))?;
        NpyArray { shape: a.shape, data: a.data.into_iter().map(|v| v as f32).collect() }
    } else {
        decode_npy::<f32>(&bytes).map_err(|m| Error::format(path, format!("{m} (or float64)")))?
    };
    Ok(array)
}

/// Decodes one `.npy` image held in memory (a file, or an entry of an `.npz`).
pub(super) fn decode_npy<T: Element>(bytes: &[u8]) -> std::result::Result<NpyArray<T>, String> {
    let mut cursor = Cursor::new(bytes);
    let header = npyz::NpyHeader::from_reader(&mut cursor).map_err(|e| format!("not a valid .npy header: {e}"))?;
    let dtype = header.dtype();
    let matches = matches!(&dtype, DType::Plain(t) if t.type_char() == T::TYPE_CHAR && t.size_field() == T::SIZE);
    if !matches {
        return Err(format!("array has dtype {} but {} was expected", dtype.descr(), T::NAME));
    }
    let shape: Vec<usize> = header.shape().iter().map(|&d| d as usize).collect();
    let count = shape.iter().try_fold(1usize, |n, &d| n.checked_mul(d));
    let available = bytes.len() as u64 - cursor.position();
    // Checked before reading so a corrupt shape cannot trigger a huge allocation.
    match count.and_then(|c| (c as u64).checked_mul(T::SIZE)) {
        Some(need) if need <= available => {}
        _ => {
            return Err(format!(
                "shape {shape:?} of {} needs more than the {available} data bytes present (truncated?)",
                T::NAME
            ));
        }
    }
    let order = header.order();
    let data: Vec<T> =
        npyz::NpyFile::with_header(header, cursor).into_vec().map_err(|e| format!("reading the array data: {e}"))?;
    let data = match order {
        npyz::Order::C => data,
        npyz::Order::Fortran => fortran_to_c(&data, &shape),
    };
    Ok(NpyArray { shape, data })
}

/// Reorders column-major data (first index fastest) into row-major order.
fn fortran_to_c<T: Copy>(data: &[T], shape: &[usize]) -> Vec<T> {
    let mut out = Vec::with_capacity(data.len());
    let mut index = vec![0usize; shape.len()];
    for _ in 0..data.len() {
        let mut offset = 0;
        for k in (0..shape.len()).rev() {
            offset = offset * shape[k] + index[k];
        }
        out.push(data[offset]);
        for k in (0..shape.len()).rev() {
            index[k] += 1;
            if index[k] < shape[k] {
                break;
            }
            index[k] = 0;
        }
    }
    out
}

/// Checks that `shape` matches `len` values, for the writers.
pub(super) fn check_shape(op: &'static str, shape: &[usize], len: usize) -> Result<()> {
    let count = shape.iter().try_fold(1usize, |n, &d| n.checked_mul(d));
    if count != Some(len) {
        return Err(Error::shape(op, format!("shape {shape:?} holds {count:?} values but {len} were given")));
    }
    Ok(())
}

/// Writes `data` (C order) with `shape` as a little-endian float32 `.npy` file, atomically.
pub fn write_npy_f32(path: impl AsRef<Path>, shape: &[usize], data: &[f32]) -> Result<()> {
    check_shape("write_npy_f32", shape, data.len())?;
    write_atomic(path, |w| encode(w, shape, data))
}

/// Writes `data` (C order) with `shape` as a little-endian int64 `.npy` file, atomically.
pub fn write_npy_i64(path: impl AsRef<Path>, shape: &[usize], data: &[i64]) -> Result<()> {
    check_shape("write_npy_i64", shape, data.len())?;
    write_atomic(path, |w| encode(w, shape, data))
}

/// Streams an array in `.npy` form (the element type's little-endian dtype) to `w`.
pub(super) fn encode<T: Element + npyz::Serialize>(
    w: impl std::io::Write,
    shape: &[usize],
    data: &[T],
) -> std::io::Result<()> {
    let shape: Vec<u64> = shape.iter().map(|&d| d as u64).collect();
    // Little-endian on every machine, like NumPy's default files.
    let dtype = T::DTYPE.parse::<npyz::TypeStr>().map_err(|e| std::io::Error::other(e.to_string()))?;
    let mut writer = npyz::WriteOptions::<T>::new().dtype(DType::Plain(dtype)).shape(&shape).writer(w).begin_nd()?;
    writer.extend(data.iter().copied())?;
    writer.finish()
}

#[cfg(test)]
#[path = "npy_tests.rs"]
mod tests;
