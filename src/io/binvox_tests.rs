use rand::{Rng, SeedableRng};

use super::*;
use crate::testing::{assert_format_err, assert_io_err, put};

fn file(dim: &str, runs: &[u8]) -> Vec<u8> {
    let mut b = format!("#binvox 1\ndim {dim}\ntranslate -0.5 0.25 1\nscale 2\ndata\n").into_bytes();
    b.extend_from_slice(runs);
    b
}

fn occupied(g: &VoxelGrid) -> Vec<[usize; 3]> {
    let [nx, ny, nz] = g.dims();
    let mut v = Vec::new();
    for x in 0..nx {
        for y in 0..ny {
            for z in 0..nz {
                if g.get(x, y, z) {
                    v.push([x, y, z]);
                }
            }
        }
    }
    v
}

#[test]
fn hand_written_cube_decodes_in_xzy_order() {
    // File order i = x*4 + z*2 + y: the runs set voxels 1, 4, 5, 6, which are
    // 1 = (x0, z0, y1), 4 = (x1, z0, y0), 5 = (x1, z0, y1), 6 = (x1, z1, y0).
    let bytes = file("2 2 2", &[0, 1, 1, 1, 0, 2, 1, 3, 0, 1]);
    let g = decode_binvox(&bytes, "mem.binvox").unwrap();
    assert_eq!(g.dims(), [2, 2, 2]);
    assert_eq!(g.translate, [-0.5, 0.25, 1.0]);
    assert_eq!(g.scale, 2.0);
    assert_eq!(occupied(&g), [[0, 1, 0], [1, 0, 0], [1, 0, 1], [1, 1, 0]]);
}

#[test]
fn hand_written_box_maps_dims_to_x_w_h() {
    // dim D=1 H=2 W=3: x < 1, z < 2, y < 3, so the grid is [1, 3, 2]. Voxel 4 of the file
    // is z = 4 / 3 = 1, y = 4 % 3 = 1.
    let bytes = file("1 2 3", &[0, 4, 1, 1, 0, 1]);
    let g = decode_binvox(&bytes, "mem.binvox").unwrap();
    assert_eq!(g.dims(), [1, 3, 2]);
    assert_eq!(occupied(&g), [[0, 1, 1]]);
    // The encoder writes the same bytes back.
    assert_eq!(encode_binvox(&g), bytes);
}

#[test]
fn random_grid_round_trips_with_long_runs() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let dims = [9, 40, 13];
    // An empty first half (runs longer than 255 must be split) and a random second half.
    let n = dims[0] * dims[1] * dims[2];
    let data: Vec<bool> = (0..n).map(|i| i > n / 2 && rng.random_bool(0.3)).collect();
    let grid = VoxelGrid::from_data(dims, data, [-0.1, 0.3, 3.5], 1.7).unwrap();
    let bytes = encode_binvox(&grid);
    let start = bytes.windows(5).position(|w| w == b"data\n").unwrap() + 5;
    let runs = &bytes[start..];
    assert!(runs.chunks(2).all(|r| r[1] >= 1), "empty run written");
    assert!(runs.chunks(2).any(|r| r[0] == 0 && r[1] == 255), "long run not split at 255");

    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("g.binvox");
    write_binvox(&p, &grid).unwrap();
    let back = read_binvox(&p).unwrap();
    assert_eq!(back, grid);
    assert_eq!(back.translate.map(f32::to_bits), grid.translate.map(f32::to_bits));
}

#[test]
fn bad_files_are_format_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cases: [(&str, Vec<u8>, &[&str]); 10] = [
        ("short.binvox", file("2 2 2", &[0, 3, 1, 2]), &["cover 5 of the 8"]),
        ("long.binvox", file("2 2 2", &[0, 3, 1, 6]), &["more than the 8"]),
        ("odd.binvox", file("2 2 2", &[0, 8, 1]), &["pairs"]),
        ("value.binvox", file("2 2 2", &[0, 4, 2, 4]), &["value 2", "0 or 1"]),
        ("magic.binvox", b"#voxels 1\ndim 1 1 1\n".to_vec(), &["not a binvox file"]),
        ("nodata.binvox", b"#binvox 1\ndim 1 1 1\ntranslate 0 0 0\n".to_vec(), &["before the `data` line"]),
        ("nodim.binvox", b"#binvox 1\ntranslate 0 0 0\nscale 1\ndata\n\x01\x01".to_vec(), &["no `dim`"]),
        ("dimword.binvox", file("2 x 2", &[1, 8]), &["`dim`", "`x`"]),
        ("dimzero.binvox", file("0 2 2", &[]), &["dims must be positive"]),
        ("keyword.binvox", b"#binvox 1\ncolour 1\ndata\n".to_vec(), &["unknown binvox header line `colour`"]),
    ];
    for (name, bytes, needles) in cases {
        let p = put(d, name, bytes);
        assert_format_err(read_binvox(&p), &p, needles);
    }
    let p = d.join("missing.binvox");
    assert_io_err(read_binvox(&p), &p);
    // In-memory decoding names the source it is given.
    assert_format_err(
        decode_binvox(&file("2 2 2", &[0, 3]), "cache/item.binvox"),
        Path::new("cache/item.binvox"),
        &["cover 3"],
    );
}
