//! NumPy `.npz` archives (a zip of `.npy` entries) of float32 arrays: model weights from
//! PyTorch exports and the preprocessing cache.

use std::io::{Cursor, Read};
use std::path::Path;

use npyz::npz::{NpzArchive, NpzWriter};
use npyz::zip::result::ZipError;
use npyz::zip::{CompressionMethod, write::FileOptions};

use super::npy::{NpyArray, check_shape, decode_npy, encode};
use super::write_atomic_bytes;
use crate::{Error, Result};

/// Reads every array of an `.npz` file, in archive order. Keys drop the `.npy` suffix
/// (`img.c1.weight.npy` -> `img.c1.weight`). Every entry must be a float32 `.npy`.
pub fn read_npz_f32(path: impl AsRef<Path>) -> Result<Vec<(String, NpyArray<f32>)>> {
    let path = path.as_ref();
    let bad = |m: String| Error::format(path, m);
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut npz =
        NpzArchive::new(std::io::BufReader::new(file)).map_err(|e| bad(format!("not a valid .npz (zip) file: {e}")))?;
    let zip = npz.zip_archive();
    let mut out = Vec::with_capacity(zip.len());
    for i in 0..zip.len() {
        let mut entry = zip.by_index(i).map_err(|e| zip_error(path, e))?;
        let file_name = entry.name().to_string();
        let name = npyz::npz::array_name_from_file_name(&file_name)
            .ok_or_else(|| bad(format!("entry `{file_name}` is not a .npy array")))?
            .to_string();
        // The declared size is only a hint (it can lie); cap the up-front reservation.
        let mut bytes = Vec::with_capacity((entry.size() as usize).min(1 << 28));
        entry.read_to_end(&mut bytes).map_err(|e| bad(format!("array `{name}`: reading the entry failed: {e}")))?;
        let array = decode_npy::<f32>(&bytes).map_err(|m| bad(format!("array `{name}`: {m}")))?;
        out.push((name, array));
    }
    Ok(out)
}

fn zip_error(path: &Path, e: ZipError) -> Error {
    match e {
        ZipError::Io(e) => Error::io(path, e),
        e => Error::format(path, format!("corrupt .npz entry: {e}")),
    }
}

/// Writes named float32 arrays (C order) as an uncompressed `.npz`, like `np.savez`,
/// atomically. Names must be non-empty and distinct.
pub fn write_npz_f32(path: impl AsRef<Path>, arrays: &[(&str, &[usize], &[f32])]) -> Result<()> {
    for (i, (name, shape, data)) in arrays.iter().enumerate() {
        if name.is_empty() || arrays[..i].iter().any(|(other, _, _)| other == name) {
            return Err(Error::InvalidArgument(format!(
                "npz array names must be non-empty and distinct, got `{name}`"
            )));
        }
        check_shape("write_npz_f32", shape, data.len())?;
    }
    let bytes = encode_npz(arrays).map_err(|e| Error::io(path.as_ref(), e))?;
    write_atomic_bytes(path, &bytes)
}

fn encode_npz(arrays: &[(&str, &[usize], &[f32])]) -> std::io::Result<Vec<u8>> {
    let mut npz = NpzWriter::new(Cursor::new(Vec::new()));
    let options = FileOptions::default().compression_method(CompressionMethod::Stored);
    for (name, shape, data) in arrays {
        let zip = npz.zip_writer();
        zip.start_file(npyz::npz::file_name_from_array_name(name), options)?;
        encode(&mut *zip, shape, data)?;
    }
    let cursor = npz.zip_writer().finish()?;
    Ok(cursor.into_inner())
}

#[cfg(test)]
#[path = "npz_tests.rs"]
mod tests;
