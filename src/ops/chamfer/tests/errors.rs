//! Bad input gives an error that says what was expected, from every public fn; never a panic
//! or a NaN.

use burn::tensor::{DType, Tensor};

use super::{ndarray, random_cloud, tensor3};
use crate::Error;
use crate::ops::chamfer::{ChamferNorm, ChamferOptions, chamfer_distance, fscore, fscore_padded, nearest_neighbors};
use crate::ops::{BatchReduction, PointReduction};

fn cloud(seed: u64, b: usize, p: usize) -> Tensor<3> {
    tensor3(&random_cloud(seed, b, p), [b, p, 3], &ndarray(), DType::F32)
}

fn with_value(b: usize, p: usize, at: (usize, usize, usize), v: f64) -> Tensor<3> {
    let mut data = random_cloud(5, b, p);
    data[(at.0 * p + at.1) * 3 + at.2] = v;
    tensor3(&data, [b, p, 3], &ndarray(), DType::F32)
}

/// The op fails with a shape error whose message contains every one of `needles`.
fn expect_shape_error<T: std::fmt::Debug>(r: crate::Result<T>, needles: &[&str]) {
    match r {
        Err(e @ Error::Shape { .. }) => {
            let msg = e.to_string();
            for n in needles {
                assert!(msg.contains(n), "message {msg:?} lacks {n:?}");
            }
        }
        other => panic!("expected a shape error mentioning {needles:?}, got {other:?}"),
    }
}

fn cd(x: Tensor<3>, y: Tensor<3>, o: ChamferOptions) -> crate::Result<crate::ops::chamfer::ChamferOutput> {
    chamfer_distance(x, y, &o)
}

#[test]
fn empty_clouds_are_refused() {
    let empty = Tensor::<3>::zeros([2, 0, 3], &ndarray());
    expect_shape_error(cd(empty.clone(), cloud(1, 2, 4), ChamferOptions::new()), &["chamfer_distance", "N = 0"]);
    expect_shape_error(cd(cloud(1, 2, 4), empty.clone(), ChamferOptions::new()), &["M = 0"]);
    expect_shape_error(
        nearest_neighbors(empty.clone(), cloud(1, 2, 4), None, None, ChamferNorm::L2Squared),
        &["nearest_neighbors", "N = 0"],
    );
    expect_shape_error(fscore(cloud(1, 2, 4), empty, 0.1), &["fscore", "M = 0"]);
    let no_items = Tensor::<3>::zeros([0, 4, 3], &ndarray());
    expect_shape_error(cd(no_items.clone(), no_items, ChamferOptions::new()), &["B = 0"]);
}

#[test]
fn non_finite_coordinates_are_refused_with_their_position() {
    for (v, what) in [(f64::NAN, "NaN"), (f64::INFINITY, "inf"), (f64::NEG_INFINITY, "-inf"), (3e18, "huge")] {
        let bad_x = with_value(2, 5, (1, 3, 2), v);
        let r = cd(bad_x.clone(), cloud(2, 2, 4), ChamferOptions::new());
        expect_shape_error(r, &["x[1, 3]", "finite"]);
        let r = cd(cloud(2, 2, 5), with_value(2, 4, (0, 2, 0), v), ChamferOptions::new().with_single_directional(true));
        expect_shape_error(r, &["y[0, 2]"]);
        expect_shape_error(nearest_neighbors(bad_x.clone(), cloud(2, 2, 4), None, None, ChamferNorm::L1), &["x[1, 3]"]);
        expect_shape_error(fscore(bad_x, cloud(2, 2, 4), 0.1), &["x[1, 3]"]);
        // A non-finite normal, too.
        let o = ChamferOptions::new().with_normals(with_value(2, 5, (0, 1, 1), v), cloud(3, 2, 4));
        let r = cd(cloud(2, 2, 5), cloud(3, 2, 4), o);
        assert!(r.is_err(), "{what} normal accepted");
        expect_shape_error(r, &["x_normals[0, 1]"]);
    }
}

#[test]
fn mismatched_shapes_are_refused() {
    expect_shape_error(cd(cloud(1, 2, 5), cloud(2, 3, 5), ChamferOptions::new()), &["batch size 2", "y has 3"]);
    let flat = Tensor::<3>::zeros([2, 5, 2], &ndarray());
    expect_shape_error(cd(flat, cloud(2, 2, 5), ChamferOptions::new()), &["[B, N, 3]", "[2, 5, 2]"]);
    expect_shape_error(fscore(cloud(1, 1, 5), cloud(2, 2, 5), 0.1), &["batch size 1"]);
    let o = ChamferOptions::new().with_normals(cloud(3, 2, 4), cloud(4, 2, 4));
    expect_shape_error(cd(cloud(1, 2, 5), cloud(2, 2, 4), o), &["normals", "[2, 5, 3]", "[2, 4, 3]"]);
}

#[test]
fn bad_lengths_are_refused() {
    let (x, y) = (cloud(1, 2, 5), cloud(2, 2, 4));
    let run = |o: ChamferOptions| cd(x.clone(), y.clone(), o);
    expect_shape_error(run(ChamferOptions::new().with_x_lengths(vec![5, 6])), &["x_lengths[1] = 6", "1..=5"]);
    expect_shape_error(run(ChamferOptions::new().with_y_lengths(vec![0, 4])), &["y_lengths[0] = 0", "1..=4"]);
    expect_shape_error(run(ChamferOptions::new().with_x_lengths(vec![5])), &["x_lengths has 1 entries", "B = 2"]);
    expect_shape_error(
        nearest_neighbors(x.clone(), y.clone(), None, Some(&[4, 5]), ChamferNorm::L2Squared),
        &["y_lengths[1] = 5"],
    );
    expect_shape_error(fscore_padded(x.clone(), y.clone(), 0.1, Some(&[0, 1]), None), &["x_lengths[0] = 0"]);
}

#[test]
fn bad_weights_and_option_combinations_are_refused() {
    let (x, y) = (cloud(1, 2, 5), cloud(2, 2, 4));
    let run = |o: ChamferOptions| cd(x.clone(), y.clone(), o);
    expect_shape_error(
        run(ChamferOptions::new().with_weights(vec![1.0, 2.0, 3.0])),
        &["weights has 3 entries", "B = 2"],
    );
    expect_shape_error(run(ChamferOptions::new().with_weights(vec![1.0, -2.0])), &["weights[1] = -2", "non-negative"]);
    expect_shape_error(run(ChamferOptions::new().with_weights(vec![f32::NAN, 1.0])), &["weights[0] = NaN"]);
    let r = run(ChamferOptions::new().with_point_reduction(PointReduction::None));
    assert!(matches!(r, Err(Error::InvalidArgument(ref m)) if m.contains("batch reduction must be none")), "{r:?}");
    let o = ChamferOptions::new()
        .with_point_reduction(PointReduction::Max)
        .with_batch_reduction(BatchReduction::None)
        .with_normals(cloud(3, 2, 5), cloud(4, 2, 4));
    assert!(matches!(run(o), Err(Error::InvalidArgument(ref m)) if m.contains("no max reduction")));
    for t in [0.0, -1.0, f32::NAN, f32::INFINITY] {
        assert!(
            matches!(fscore(x.clone(), y.clone(), t), Err(Error::InvalidArgument(ref m)) if m.contains("threshold")),
            "threshold {t}"
        );
    }
}

#[test]
fn value_accessors_say_which_kind_they_hold() {
    let out = cd(cloud(1, 2, 5), cloud(2, 2, 4), ChamferOptions::new()).unwrap();
    assert!(matches!(out.distance.clone().per_point(), Err(Error::InvalidArgument(_))));
    assert_eq!(out.distance.reduced().unwrap().dims(), [1]);
}
