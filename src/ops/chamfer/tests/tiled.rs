//! The tiled brute-force search (the wgpu path) run on ndarray with tiny budgets, so that
//! item chunks, row tiles and ragged last tiles all occur, against the naive search.

use burn::tensor::DType;

use super::naive::{self, HostCloud};
use super::{ndarray, poison_padding, random_cloud, tensor3, to_i64};
use crate::ops::chamfer::ChamferNorm;
use crate::ops::chamfer::input::{CloudPair, zero_padding};
use crate::ops::chamfer::tiled;

#[test]
fn tiled_search_matches_naive_for_any_budget() {
    let device = ndarray();
    let (b, n, m) = (3, 11, 6);
    let (xl, yl) = (vec![11, 5, 1], vec![6, 2, 4]);
    let mut x = random_cloud(31, b, n);
    let mut y = random_cloud(32, b, m);
    poison_padding(&mut x, n, &xl, f64::NAN);
    poison_padding(&mut y, m, &yl, -1e30);
    // Far from the origin: the centring must keep |y|^2 - 2 x.y from cancelling.
    for v in x.iter_mut().chain(y.iter_mut()) {
        *v += 1000.0;
    }
    let hx = HostCloud { data: x.clone(), p: n, lengths: xl.clone() };
    let hy = HostCloud { data: y.clone(), p: m, lengths: yl.clone() };
    let xt = tensor3(&x, [b, n, 3], &device, DType::F32);
    let yt = tensor3(&y, [b, m, 3], &device, DType::F32);
    let pair = CloudPair::new("test", &xt, &yt, Some(&xl), Some(&yl)).unwrap();
    let xt = zero_padding(xt, &xl);
    let yt = zero_padding(yt, &yl);
    for norm in [ChamferNorm::L2Squared, ChamferNorm::L1] {
        let (want, _) = naive::nearest_one(&hx, &hy, norm);
        let want: Vec<i64> = want.into_iter().map(|i| i as i64).collect();
        // From one row of one item per tile, through several items with ragged row tiles,
        // to everything at once.
        for budget in [1, 7, 13, 40, 1 << 20] {
            let got = to_i64(tiled::nearest_one(xt.clone(), yt.clone(), &pair, norm, budget));
            assert_eq!(got, want, "{norm:?}, budget {budget}");
        }
    }
}

#[test]
fn host_backends_take_the_kd_tree_path() {
    use crate::ops::chamfer::nearest::is_host_cpu;
    use burn::tensor::Device;
    assert!(is_host_cpu(&ndarray()));
    assert!(is_host_cpu(&Device::flex()));
    assert!(is_host_cpu(&Device::flex().autodiff()));
    if let Some(gpu) = crate::backend::test_wgpu_device() {
        assert!(!is_host_cpu(&gpu));
        assert!(!is_host_cpu(&gpu.autodiff()));
    }
}
