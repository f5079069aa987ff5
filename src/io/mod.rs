//! File formats: OBJ, PLY, binvox, images and `.npy`/`.npz`. Every reader names the file
//! in its errors; every writer writes atomically.

mod atomic;
mod binvox;
mod image;
mod json;
mod npy;
mod npz;
mod obj;
mod obj_scan;
mod ply;
mod points;
mod table;

pub use self::image::{ImageOptions, composite, image_to_chw, load_image_rgb, load_image_rgba, write_png};
pub use atomic::{write_atomic, write_atomic_bytes};
pub use binvox::{decode_binvox, encode_binvox, read_binvox, write_binvox};
pub use json::{read_json, write_json};
pub use npy::{NpyArray, read_npy_f32, read_npy_f64, read_npy_i64, write_npy_f32, write_npy_i64};
pub use npz::{read_npz_f32, write_npz_f32};
pub use obj::{FaceMaterials, ObjContents, ObjOptions, read_obj, read_obj_with, write_obj};
pub use ply::{PlyFormat, read_ply_mesh, read_ply_points, write_ply_mesh, write_ply_points};
pub use points::{read_mesh, read_points, write_points};
pub use table::read_table;
