use burn::tensor::{DType, Device, FloatDType, Tensor, TensorData};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{FfdBasis, ffd_deform, ffd_deform_grid, ffd_displace_grid};
use crate::Error;
use crate::geometry::{FfdLattice, TriMesh, Vec3};

#[allow(deprecated)]
fn ndarray() -> Device {
    Device::ndarray()
}

fn refdata(name: &str) -> (Vec<usize>, Vec<f32>) {
    let path = crate::testing::refdata(&format!("{name}.npy"));
    let path = path.display();
    let file = std::fs::File::open(path.to_string()).unwrap_or_else(|e| panic!("{path}: {e}"));
    let npy = npyz::NpyFile::new(std::io::BufReader::new(file)).unwrap_or_else(|e| panic!("{path}: {e}"));
    let shape = npy.shape().iter().map(|&d| d as usize).collect();
    (shape, npy.into_vec::<f32>().unwrap_or_else(|e| panic!("{path}: {e}")))
}

fn to_vec(t: Tensor<3>) -> Vec<f32> {
    t.try_into_vec_as::<f32>().unwrap()
}

fn random_points(rng: &mut ChaCha8Rng, n: usize, lo: f32, hi: f32) -> Vec<Vec3> {
    (0..n).map(|_| [0; 3].map(|_| rng.random_range(lo..hi))).collect()
}

fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

/// Forward `out` and `gradD` of `L = sum(G * p')` against the PyTorch reference.
fn check_refdata(tag: &str) {
    let (pshape, points) = refdata(&format!("{tag}_points"));
    let (dshape, d) = refdata(&format!("{tag}_D"));
    let (_, g) = refdata(&format!("{tag}_G"));
    let (_, out_ref) = refdata(&format!("{tag}_out"));
    let (gshape, grad_ref) = refdata(&format!("{tag}_gradD"));
    let (b, n) = (pshape[0], pshape[1]);
    assert_eq!(dshape, [b, 4, 4, 4, 3]);
    assert_eq!(gshape, dshape);
    let templates: Vec<Vec<Vec3>> =
        points.chunks_exact(n * 3).map(|item| item.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect()).collect();
    let refs: Vec<&[Vec3]> = templates.iter().map(|t| t.as_slice()).collect();

    let device = ndarray().autodiff();
    let basis = FfdBasis::from_templates(&refs, [3, 3, 3], &device).unwrap();
    assert_eq!([basis.batch_size(), basis.num_points(), basis.num_control_points()], [b, n, 64]);
    let offsets = Tensor::<5>::from_data(TensorData::new(d, [b, 4, 4, 4, 3]), &device).require_grad();
    let out = basis.deform_grid(offsets.clone()).unwrap();
    let g = Tensor::<3>::from_data(TensorData::new(g, [b, n, 3]), &device);
    let grads = (out.clone() * g).sum().backward();
    let grad = offsets.grad(&grads).unwrap().try_into_vec_as::<f32>().unwrap();

    // Points are in [0, 1): absolute 1e-5 is ~100 f32 ulps at 1.
    let out_err = max_abs_diff(&to_vec(out.inner()), &out_ref);
    assert!(out_err <= 1e-5, "{tag}: max |out - ref| = {out_err}");
    // gradD sums N terms B * G, so its size grows with N: relative to the largest entry.
    let scale = grad_ref.iter().fold(0f32, |m, v| m.max(v.abs()));
    let grad_err = max_abs_diff(&grad, &grad_ref);
    assert!(grad_err <= 1e-5 * scale, "{tag}: max |gradD - ref| = {grad_err}, max |ref| = {scale}");
}

#[test]
fn matches_reference_b16_n1024() {
    check_refdata("ffd_b16_n1024");
}

#[test]
fn matches_reference_b1_n16384() {
    check_refdata("ffd_b1_n16384");
}

#[test]
fn zero_offsets_are_the_identity_inside_and_outside_the_box() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let device = ndarray();
    let template = random_points(&mut rng, 500, 0.0, 1.0);
    let lattice = FfdLattice::from_points(&template, [3, 3, 3]).unwrap();
    for pts in [template.clone(), random_points(&mut rng, 500, -0.1, 1.1)] {
        let basis = FfdBasis::new(&lattice, &pts, &device).unwrap();
        let out = to_vec(basis.deform(Tensor::zeros([1, 64, 3], &device)).unwrap());
        let flat: Vec<f32> = pts.iter().flatten().copied().collect();
        let err = max_abs_diff(&out, &flat);
        assert!(err <= 1e-6, "max |p' - p| = {err}");
    }
}

#[test]
fn matches_the_naive_triple_sum_for_degree_2_3_4_and_other_point_sets() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let degree = [2, 3, 4];
    let device = ndarray();
    let (b, c) = (2, 3 * 4 * 5);
    let templates: Vec<Vec<Vec3>> = (0..b).map(|_| random_points(&mut rng, 40, -1.0, 1.0)).collect();
    let grids: Vec<Vec<Vec<Vec<[f64; 3]>>>> = (0..b)
        .map(|_| {
            (0..3)
                .map(|_| {
                    (0..4)
                        .map(|_| (0..5).map(|_| [0; 3].map(|_| rng.random_range(-0.3..0.3f32) as f64)).collect())
                        .collect()
                })
                .collect()
        })
        .collect();
    let flat_offsets: Vec<f32> = grids.iter().flatten().flatten().flatten().flatten().map(|&v| v as f32).collect();
    assert_eq!(flat_offsets.len(), b * c * 3);
    let refs: Vec<&[Vec3]> = templates.iter().map(|t| t.as_slice()).collect();
    let basis = FfdBasis::from_templates(&refs, degree, &device).unwrap();
    let grid = Tensor::<5>::from_data(TensorData::new(flat_offsets.clone(), [b, 3, 4, 5, 3]), &device);
    let out = to_vec(basis.deform_grid(grid.clone()).unwrap());
    for item in 0..b {
        let lattice = FfdLattice::from_points(&templates[item], degree).unwrap();
        for (n, p) in templates[item].iter().enumerate() {
            let want = crate::geometry::ffd_lattice_naive(&lattice.bbox, degree, &grids[item], *p);
            for a in 0..3 {
                let got = out[(item * 40 + n) * 3 + a];
                assert!((f64::from(got) - want[a]).abs() < 1e-5, "item {item} point {n}: {got} vs {}", want[a]);
            }
        }
        // Another point set of the same template (a mesh), with the TEMPLATE's lattice.
        let mesh = TriMesh::new(random_points(&mut rng, 30, -1.05, 1.05), vec![[0, 1, 2], [3, 4, 5]]).unwrap();
        let mesh_basis = FfdBasis::new(&lattice, mesh.vertices(), &device).unwrap();
        let item_grid = grid.clone().narrow(0, item, 1);
        let moved = to_vec(mesh_basis.deform_grid(item_grid).unwrap());
        let item_offsets: Vec<Vec3> =
            flat_offsets[item * c * 3..(item + 1) * c * 3].chunks_exact(3).map(|d| [d[0], d[1], d[2]]).collect();
        let cpu = lattice.deform_mesh(&mesh, &item_offsets).unwrap();
        for (n, p) in mesh.vertices().iter().enumerate() {
            let want = crate::geometry::ffd_lattice_naive(&lattice.bbox, degree, &grids[item], *p);
            for a in 0..3 {
                assert!((f64::from(moved[n * 3 + a]) - want[a]).abs() < 1e-5, "mesh vertex {n}");
                assert!((f64::from(cpu.vertices()[n][a]) - want[a]).abs() < 1e-5, "cpu mesh vertex {n}");
            }
        }
        assert_eq!(cpu.triangles(), mesh.triangles());
    }
}

/// `p + basis D` against the naive triple sum, for points inside and outside the box.
#[test]
fn displace_grid_matches_the_naive_triple_sum() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let degree = [3, 3, 3];
    let device = Device::flex();
    let template = random_points(&mut rng, 50, -0.5, 0.5);
    let lattice = FfdLattice::from_points(&template, degree).unwrap();
    let points = random_points(&mut rng, 30, -0.6, 0.6);
    let grid: Vec<Vec<Vec<[f64; 3]>>> = (0..4)
        .map(|_| {
            (0..4).map(|_| (0..4).map(|_| [0; 3].map(|_| rng.random_range(-0.2..0.2f32) as f64)).collect()).collect()
        })
        .collect();
    let flat: Vec<f32> = grid.iter().flatten().flatten().flatten().map(|&v| v as f32).collect();
    let basis = FfdBasis::new(&lattice, &points, &device).unwrap();
    let p = Tensor::<3>::from_data(TensorData::new(points.as_flattened().to_vec(), [1, 30, 3]), &device);
    let d = Tensor::<5>::from_data(TensorData::new(flat, [1, 4, 4, 4, 3]), &device);
    let out = to_vec(ffd_displace_grid(p.clone(), basis.basis().clone(), d.clone()).unwrap());
    for (n, q) in points.iter().enumerate() {
        let want = crate::geometry::ffd_lattice_naive(&lattice.bbox, degree, &grid, *q);
        for a in 0..3 {
            assert!((f64::from(out[n * 3 + a]) - want[a]).abs() < 1e-5, "point {n}: {} vs {}", out[n * 3 + a], want[a]);
        }
    }
    let e = ffd_displace_grid(p, basis.basis().clone(), d.narrow(1, 0, 3)).unwrap_err().to_string();
    assert!(e.contains("ffd_displace_grid") && e.contains("[1, 3, 4, 4, 3]"), "{e}");
}

/// f64 tensors on ndarray for finite differences.
fn f64_tensor<const D: usize>(values: Vec<f64>, shape: [usize; D], device: &Device) -> Tensor<D> {
    Tensor::from_data(TensorData::new(values, shape), (device, DType::F64))
}

#[test]
fn gradient_matches_finite_differences_in_f64() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let device = ndarray().autodiff();
    let degree = [2, 3, 1];
    let (b, n, c) = (2, 7, 3 * 4 * 2);
    // One shared template (basis batch 1) broadcast against two offset sets.
    let template = random_points(&mut rng, n, 0.0, 2.0);
    let basis = FfdBasis::from_template(&template, degree, &device).unwrap().cast(FloatDType::F64);
    let d0: Vec<f64> = (0..b * c * 3).map(|_| rng.random_range(-0.2..0.2)).collect();
    let w: Vec<f64> = (0..b * n * 3).map(|_| rng.random_range(-1.0..1.0)).collect();
    // A nonlinear loss so that the gradient depends on D: L = sum(W * p'^2).
    let loss = |d: Tensor<3>| {
        let out = basis.deform(d).unwrap();
        (out.clone() * out * f64_tensor(w.clone(), [b, n, 3], &device)).sum()
    };
    let d = f64_tensor(d0.clone(), [b, c, 3], &device).require_grad();
    let grads = loss(d.clone()).backward();
    let analytic = d.grad(&grads).unwrap().try_into_vec_as::<f64>().unwrap();
    let h = 1e-6;
    for idx in 0..d0.len() {
        let eval = |delta: f64| {
            let mut v = d0.clone();
            v[idx] += delta;
            loss(f64_tensor(v, [b, c, 3], &device)).into_scalar::<f64>()
        };
        let fd = (eval(h) - eval(-h)) / (2.0 * h);
        assert!(
            (fd - analytic[idx]).abs() <= 1e-7 * (1.0 + fd.abs()),
            "dL/dD[{idx}]: analytic {} vs FD {fd}",
            analytic[idx]
        );
    }
}

#[test]
fn wgpu_matches_ndarray() {
    let Some(wgpu) = crate::backend::test_wgpu_device() else { return };
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    let templates: Vec<Vec<Vec3>> = (0..2).map(|_| random_points(&mut rng, 32, 0.0, 1.0)).collect();
    let refs: Vec<&[Vec3]> = templates.iter().map(|t| t.as_slice()).collect();
    let d: Vec<f32> = (0..2 * 64 * 3).map(|_| rng.random_range(-0.1..0.1)).collect();
    let g: Vec<f32> = (0..2 * 32 * 3).map(|_| rng.random_range(-1.0..1.0)).collect();
    let run = |device: Device| {
        let device = device.autodiff();
        let basis = FfdBasis::from_templates(&refs, [3, 3, 3], &device).unwrap();
        let offsets = Tensor::<5>::from_data(TensorData::new(d.clone(), [2, 4, 4, 4, 3]), &device).require_grad();
        let out = basis.deform_grid(offsets.clone()).unwrap();
        let grads =
            (out.clone() * Tensor::<3>::from_data(TensorData::new(g.clone(), [2, 32, 3]), &device)).sum().backward();
        let grad = offsets.grad(&grads).unwrap().try_into_vec_as::<f32>().unwrap();
        (to_vec(out.inner()), grad)
    };
    let (out_nd, grad_nd) = run(ndarray());
    let (out_gpu, grad_gpu) = run(wgpu);
    assert!(max_abs_diff(&out_nd, &out_gpu) <= 1e-4);
    assert!(max_abs_diff(&grad_nd, &grad_gpu) <= 1e-4);
}

#[test]
fn rejects_mismatched_shapes_with_exact_messages() {
    let device = ndarray();
    let template = [[0.0, 0.0, 0.0], [1.0, 2.0, 3.0], [0.5, 0.5, 0.5]];
    let basis = FfdBasis::from_template(&template, [3, 3, 3], &device).unwrap();
    let shape_err = |r: crate::Result<Tensor<3>>| match r {
        Err(Error::Shape { op, message }) => format!("{op}: {message}"),
        other => panic!("expected a shape error, got {other:?}"),
    };
    // C does not match the degree.
    let e = shape_err(basis.deform(Tensor::zeros([1, 27, 3], &device)));
    assert_eq!(
        e,
        "ffd_deform: the basis has C = 64 control points, so lattice_points and offsets must be [B, 64, 3]; \
         got basis [1, 3, 64], lattice_points [1, 64, 3], offsets [1, 27, 3]"
    );
    // Not xyz.
    let e = shape_err(basis.deform(Tensor::zeros([1, 64, 2], &device)));
    assert!(e.contains("must be [B, C, 3] (x, y, z)"), "{e}");
    // Grid of the wrong degree (same C = 64).
    let e = shape_err(basis.deform_grid(Tensor::zeros([1, 2, 4, 8, 3], &device)));
    assert_eq!(e, "FfdBasis::deform_grid: degree [3, 3, 3] needs offsets [B, 4, 4, 4, 3], got [1, 2, 4, 8, 3]");
    // Batch mismatch: basis 2, offsets 3.
    let two = FfdBasis::from_templates(&[&template, &template], [3, 3, 3], &device).unwrap();
    let e = shape_err(two.deform(Tensor::zeros([3, 64, 3], &device)));
    assert!(e.contains("batch sizes must each be 1 or the common batch size B = 3"), "{e}");
    let e = shape_err(ffd_deform_grid(
        two.basis().clone(),
        two.lattice_points().clone(),
        Tensor::zeros([2, 3, 3, 3, 3], &device),
    ));
    assert!(e.starts_with("ffd_deform_grid: the basis has C = 64"), "{e}");
    // Mixed autodiff and plain devices.
    let e = shape_err(ffd_deform(
        basis.basis().clone(),
        basis.lattice_points().clone(),
        Tensor::zeros([1, 64, 3], &device.clone().autodiff()),
    ));
    assert!(e.contains("must share one device"), "{e}");
    // Precomputed rows of another length.
    let lattice = FfdLattice::from_points(&template, [3, 3, 3]).unwrap();
    let rows = lattice.basis(&template).unwrap();
    let err = FfdBasis::from_precomputed_batch(&[(lattice, &rows), (lattice, &rows[..128])], &device).unwrap_err();
    assert_eq!(
        err.to_string(),
        "FfdBasis::from_precomputed_batch: item 1: basis has 128 values, expected N x C = 3 x 64 like item 0"
    );
    // Templates that cannot carry a lattice.
    let flat = [[0.0, 0.0, 1.0], [1.0, 1.0, 1.0]];
    let err = FfdBasis::from_templates(&[&template, &flat], [3, 3, 3], &device).unwrap_err().to_string();
    assert!(err.contains("template 1") && err.contains("flat along z"), "{err}");
    let nan = [[0.0, 0.0, 0.0], [f32::NAN, 1.0, 1.0]];
    let err = FfdBasis::new(&lattice, &nan, &device).unwrap_err().to_string();
    assert!(err.contains("non-finite"), "{err}");
}
