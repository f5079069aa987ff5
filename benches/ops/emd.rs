//! EMD: the exact solver on the refdata clouds (SciPy's linear_sum_assignment took 88 / 530 /
//! 3160 ms for 1024 / 2048 / 4096 points on a loaded 2-core machine) and on dissimilar pairs
//! (a template against another shape, where transport is not local: chair vs airplane surface
//! samples, a sphere vs a shifted box), the approximate auction at 1024 points (target 10 ms),
//! and the loss forward + backward on each backend. With `DEFORMNET_BENCH_JSON` set the
//! dissimilar clouds are also written beside it (`emd_pairs/NAME_N_{x,y}.npy`) for
//! `benches/refbench/emd_pairs.py`, SciPy's side.

use std::hint::black_box;

use burn::tensor::{Device, Tensor, TensorData};
use deformnet::backend::{self, BackendKind};
use deformnet::geometry::{Vec3, vec3s_from_flat as points};
use deformnet::ops::BatchReduction;
use deformnet::ops::emd::{AuctionOptions, EmdMethod, emd_approx, emd_distance, emd_exact, emd_loss, emd_matching};

use super::timing::time_case;

const REFDATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/refdata");

/// A refdata `.npy` of float32 points, flattened; `None` (with a note) if it cannot be read.
fn refdata(name: &str) -> Option<(Vec<usize>, Vec<f32>)> {
    let path = format!("{REFDATA}/{name}.npy");
    let read = || -> std::io::Result<(Vec<usize>, Vec<f32>)> {
        let bytes = std::fs::read(&path)?;
        let npy = npyz::NpyFile::new(&bytes[..])?;
        let shape = npy.shape().iter().map(|&d| d as usize).collect();
        Ok((shape, npy.into_vec()?))
    };
    read().map_err(|e| println!("skipped: {path}: {e}")).ok()
}

/// `n` surface samples of each cloud of the dissimilar pairs, named as the bench cases name them.
fn dissimilar_pairs(n: usize) -> Vec<(&'static str, Vec<Vec3>, Vec<Vec3>)> {
    use deformnet::data::{Category, synth};
    use deformnet::geometry::{SurfaceNormals, TriMesh, primitives, sample_surface};
    let sample = |mesh: &TriMesh, seed| {
        sample_surface(mesh, n, seed, SurfaceNormals::Omit).expect("a mesh with area").into_points()
    };
    let (chair, airplane) = (
        synth::generate(Category::Chair, 1).expect("a chair"),
        synth::generate(Category::Airplane, 2).expect("an airplane"),
    );
    let sphere = primitives::uv_sphere([0.0; 3], 0.5, 24, 48).expect("a sphere");
    let boxed = primitives::cuboid([0.5, 0.0, 0.0], [0.3, 0.3, 0.3]).expect("a box");
    vec![
        ("chair-vs-airplane", sample(&chair.mesh, 3), sample(&airplane.mesh, 4)),
        ("sphere-vs-shifted-box", sample(&sphere, 5), sample(&boxed, 6)),
    ]
}

/// Writes a pair for SciPy's side (only when the run records its results).
fn save_pair(pair: &str, n: usize, x: &[Vec3], y: &[Vec3]) {
    let Some(json) = std::env::var_os("DEFORMNET_BENCH_JSON") else {
        return;
    };
    let dir = std::path::Path::new(&json).with_file_name("emd_pairs");
    for (side, cloud) in [("x", x), ("y", y)] {
        let flat: Vec<f32> = cloud.iter().flatten().copied().collect();
        let path = dir.join(format!("{pair}_{n}_{side}.npy"));
        if let Err(e) = std::fs::create_dir_all(&dir)
            .map_err(|e| e.to_string())
            .and_then(|()| deformnet::io::write_npy_f32(&path, &[n, 3], &flat).map_err(|e| e.to_string()))
        {
            eprintln!("cannot write {}: {e}", path.display());
        }
    }
}

pub fn bench(run: &dyn Fn(&str) -> bool) {
    for n in [1024, 2048, 4096] {
        let name = format!("emd exact {n} (refdata)");
        if !run(&name) {
            continue;
        }
        let (Some((_, x)), Some((_, y))) = (refdata(&format!("emd_{n}_x")), refdata(&format!("emd_{n}_y"))) else {
            continue;
        };
        let (x, y) = (points(&x), points(&y));
        time_case(&name, 1, 10, 20.0, || {
            black_box(emd_exact(&x, &y).ok());
        });
    }
    for n in [1024, 2048, 4096] {
        for (pair, x, y) in dissimilar_pairs(n) {
            let name = format!("emd exact dissimilar {pair} {n}");
            if !run(&name) {
                continue;
            }
            save_pair(pair, n, &x, &y);
            time_case(&name, 1, 10, 20.0, || {
                black_box(emd_exact(&x, &y).ok());
            });
        }
    }
    let name = "emd approx 1024 (refdata, 1% gap)";
    if run(name)
        && let (Some((_, x)), Some((_, y))) = (refdata("emd_1024_x"), refdata("emd_1024_y"))
    {
        let (x, y) = (points(&x), points(&y));
        let options = AuctionOptions::default();
        time_case(name, 2, 30, 10.0, || {
            black_box(emd_approx(&x, &y, &options).ok());
        });
    }
    // The loss on a training-sized batch (the Chamfer refdata clouds, 16 x 1024).
    let (Some((shape, x)), Some((_, y))) = (refdata("chamfer_1024_x"), refdata("chamfer_1024_y")) else {
        return;
    };
    for kind in BackendKind::ALL {
        let loss_name = format!("emd loss B16x1024 fwd+bwd, fixed matching, {kind}");
        let full_name = format!("emd_distance approx B16x1024 fwd+bwd, {kind}");
        if !run(&loss_name) && !run(&full_name) {
            continue;
        }
        let device = match backend::autodiff_device(kind, None) {
            Ok(d) => d,
            Err(e) => {
                println!("skipped {kind}: {e}");
                continue;
            }
        };
        let tensor = |v: &[f32], d: &Device| Tensor::<3>::from_data(TensorData::new(v.to_vec(), shape.clone()), d);
        let (pred, target) = (tensor(&x, &device).require_grad(), tensor(&y, &device));
        let method = EmdMethod::Approx(AuctionOptions::default());
        let Ok(matching) = emd_matching(&pred, &target, method) else {
            println!("skipped {kind}: matching failed");
            continue;
        };
        if run(&loss_name) {
            time_case(&loss_name, 2, 20, 10.0, || {
                if let Ok(loss) = emd_loss(pred.clone(), target.clone(), matching.clone(), BatchReduction::Mean) {
                    black_box(pred.grad(&loss.backward()));
                }
            });
        }
        if run(&full_name) {
            time_case(&full_name, 1, 10, 10.0, || {
                if let Ok(loss) = emd_distance(pred.clone(), target.clone(), method, BatchReduction::Mean) {
                    black_box(pred.grad(&loss.backward()));
                }
            });
        }
    }
}
