use super::*;
use crate::testing::{assert_format_err, assert_io_err, put};

#[test]
fn reads_reference_weights() {
    let arrays = read_npz_f32(crate::testing::refdata("netsmall_init_weights.npz")).unwrap();
    let c1 = arrays.iter().find(|(k, _)| k == "img.c1.weight").expect("img.c1.weight");
    assert_eq!(c1.1.shape, [8, 3, 3, 3]);
    assert!(arrays.iter().any(|(k, a)| k == "head.bias" && a.shape == [3]));
    // The README gives the parameter count of the reference network.
    let total: usize = arrays.iter().map(|(_, a)| a.data.len()).sum();
    assert_eq!(total, 235_251);
    assert!(arrays.iter().all(|(_, a)| a.data.len() == a.shape.iter().product::<usize>()));
}

#[test]
fn round_trip_keeps_names_order_and_bits() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("cache.npz");
    let a: Vec<f32> = (0..6).map(|i| i as f32 * 0.1 - 0.25).collect();
    let b = vec![-0.0f32, 1e-45, f32::MIN];
    let arrays: [(&str, &[usize], &[f32]); 3] = [("z.points", &[2, 3], &a), ("a.b", &[3], &b), ("scalar", &[], &[4.5])];
    write_npz_f32(&p, &arrays).unwrap();
    let back = read_npz_f32(&p).unwrap();
    assert_eq!(back.len(), 3);
    for ((name, shape, data), (bn, ba)) in arrays.iter().zip(&back) {
        assert_eq!(name, bn);
        assert_eq!(*shape, &ba.shape[..]);
        assert_eq!(
            data.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            ba.data.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
    }

    let dup: [(&str, &[usize], &[f32]); 2] = [("x", &[1], &[1.0]), ("x", &[1], &[2.0])];
    assert!(matches!(write_npz_f32(&p, &dup), Err(Error::InvalidArgument(_))));
    let bad_shape: [(&str, &[usize], &[f32]); 1] = [("x", &[2], &[1.0])];
    assert!(matches!(write_npz_f32(&p, &bad_shape), Err(Error::Shape { .. })));
}

#[test]
fn bad_archives_are_format_errors() {
    let dir = tempfile::tempdir().unwrap();
    let p = put(dir.path(), "empty.npz", b"");
    assert_format_err(read_npz_f32(&p), &p, &["not a valid .npz"]);

    // An archive holding a float64 array.
    let mut npz = NpzWriter::new(Cursor::new(Vec::new()));
    let options = FileOptions::default().compression_method(CompressionMethod::Stored);
    {
        use npyz::WriterBuilder;
        let mut w = npz.array::<f64>("weights", options).unwrap().default_dtype().shape(&[2]).begin_nd().unwrap();
        w.extend([1.0f64, 2.0]).unwrap();
        w.finish().unwrap();
    }
    let bytes = npz.zip_writer().finish().unwrap().into_inner();
    let p = put(dir.path(), "f64.npz", &bytes);
    assert_format_err(read_npz_f32(&p), &p, &["array `weights`", "'<f8'", "float32"]);

    let p = dir.path().join("missing.npz");
    assert_io_err(read_npz_f32(&p), &p);
}
