use super::*;
use crate::testing::{assert_format_err, assert_io_err, put};

use crate::testing::refdata;

#[test]
fn reads_reference_arrays() {
    let x = read_npy_f32(refdata("chamfer_1024_x.npy")).unwrap();
    assert_eq!(x.shape, [16, 1024, 3]);
    assert_eq!(x.data.len(), 16 * 1024 * 3);
    // The README says every input was drawn uniformly from [0, 1)^3.
    assert!(x.data.iter().all(|v| (0.0..1.0).contains(v)));

    let a = read_npy_i64(refdata("emd_1024_assignment.npy")).unwrap();
    assert_eq!(a.shape, [1024]);
    // An optimal bijection: a permutation of 0..1024.
    let mut sorted = a.data.clone();
    sorted.sort_unstable();
    assert_eq!(sorted, (0..1024).collect::<Vec<i64>>());

    let cd = read_npy_f64(refdata("chamfer_1024_cd_ref.npy")).unwrap();
    assert_eq!(cd.shape, [16]);
    let mean = cd.data.iter().sum::<f64>() / 16.0;
    assert!((mean - 0.007408913756335852).abs() < 1e-15, "{mean}");
}

#[test]
fn wrong_dtype_names_both() {
    let p = refdata("emd_1024_assignment.npy");
    assert_format_err(read_npy_f32(&p), &p, &["'<i8'", "float32"]);
    let p = refdata("chamfer_1024_x.npy");
    assert_format_err(read_npy_f64(&p), &p, &["'<f4'", "float64"]);
    assert_format_err(read_npy_i64(&p), &p, &["'<f4'", "int64"]);
}

#[test]
fn f32_round_trip_is_exact() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("a.npy");
    let data: Vec<f32> = (0..24).map(|i| (i as f32 - 11.5) / 7.0).chain([-0.0, f32::MAX, 1e-45]).collect();
    let shape = [3, 3, 3];
    write_npy_f32(&p, &shape, &data).unwrap();
    let back = read_npy_f32(&p).unwrap();
    assert_eq!(back.shape, shape);
    assert_eq!(
        back.data.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        data.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
    // NumPy's layout: magic, version, then a header naming little-endian float32.
    let bytes = std::fs::read(&p).unwrap();
    assert_eq!(&bytes[..6], b"\x93NUMPY");
    assert!(String::from_utf8_lossy(&bytes[..bytes.len() - 108]).contains("'descr': '<f4'"));

    assert!(matches!(write_npy_f32(&p, &[2, 2], &data), Err(Error::Shape { .. })));
}

/// A `.npy` file written out by hand: version 1.0 header padded to 64 bytes.
fn npy_bytes(header: &str, data: &[u8]) -> Vec<u8> {
    let mut h = header.to_string();
    while !(10 + h.len() + 1).is_multiple_of(64) {
        h.push(' ');
    }
    h.push('\n');
    let mut b = b"\x93NUMPY\x01\x00".to_vec();
    b.extend((h.len() as u16).to_le_bytes());
    b.extend(h.as_bytes());
    b.extend(data);
    b
}

#[test]
fn fortran_order_and_big_endian_are_converted() {
    let dir = tempfile::tempdir().unwrap();
    // Column-major storage of [[1, 2, 3], [4, 5, 6]].
    let data: Vec<u8> = [1.0f32, 4.0, 2.0, 5.0, 3.0, 6.0].iter().flat_map(|v| v.to_le_bytes()).collect();
    let p = put(dir.path(), "f.npy", npy_bytes("{'descr': '<f4', 'fortran_order': True, 'shape': (2, 3), }", &data));
    let a = read_npy_f32(&p).unwrap();
    assert_eq!(a.shape, [2, 3]);
    assert_eq!(a.data, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);

    let data: Vec<u8> = [1.5f32, -2.0].iter().flat_map(|v| v.to_be_bytes()).collect();
    let p = put(dir.path(), "be.npy", npy_bytes("{'descr': '>f4', 'fortran_order': False, 'shape': (2,), }", &data));
    assert_eq!(read_npy_f32(&p).unwrap().data, [1.5, -2.0]);
}

#[test]
fn bad_files_are_format_errors() {
    let dir = tempfile::tempdir().unwrap();
    let full = std::fs::read(refdata("chamfer_1024_x.npy")).unwrap();
    let p = put(dir.path(), "cut.npy", &full[..full.len() - 5]);
    assert_format_err(read_npy_f32(&p), &p, &["[16, 1024, 3]", "truncated"]);
    let p = put(dir.path(), "empty.npy", b"");
    assert_format_err(read_npy_f32(&p), &p, &["not a valid .npy header"]);
    // A header claiming 10^15 values must fail on the size check, not allocate.
    let p = put(
        dir.path(),
        "huge.npy",
        npy_bytes("{'descr': '<f4', 'fortran_order': False, 'shape': (1000000000000000,), }", &[0; 8]),
    );
    assert_format_err(read_npy_f32(&p), &p, &["truncated"]);
    let p = dir.path().join("missing.npy");
    assert_io_err(read_npy_f32(&p), &p);
    assert_io_err(read_npy_f64(&p), &p);
    assert_io_err(read_npy_i64(&p), &p);
}
