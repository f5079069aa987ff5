//! EMD: the exact solver on the refdata clouds (SciPy's linear_sum_assignment took 88 / 530 /
//! 3160 ms for 1024 / 2048 / 4096 points on a loaded 2-core machine), the approximate
//! auction at 1024 points (target 10 ms), and the loss forward + backward on each backend.

use std::hint::black_box;

use burn::tensor::{Device, Tensor, TensorData};
use deformnet::backend::{self, BackendKind};
use deformnet::geometry::vec3s_from_flat as points;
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
