//! Chamfer distance, forward + backward on autodiff devices: DeformNet's loss at batch 16 x
//! 1024 points and one 16384-point pair. Targets on CPU: <= 8 ms and <= 12 ms (SciPy cKDTree,
//! forward only: 22 and 27 ms; PyTorch matmul form fwd+bwd: 800-1240 and 11800 ms).

use burn::tensor::{Device, Tensor, TensorData};
use deformnet::backend::{BackendKind, autodiff_device};
use deformnet::ops::chamfer::{ChamferNorm, ChamferOptions, chamfer_distance, nearest_neighbors};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::timing::time_case;

fn cloud(seed: u64, b: usize, n: usize, device: &Device) -> Tensor<3> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let data: Vec<f32> = (0..b * n * 3).map(|_| rng.random::<f32>()).collect();
    Tensor::from_data(TensorData::new(data, [b, n, 3]), device)
}

/// One training-style step: loss, backward, and a read of both gradients (which also waits
/// for an asynchronous device).
fn step(x: &Tensor<3>, y: &Tensor<3>, options: &ChamferOptions) -> f32 {
    let loss = chamfer_distance(x.clone(), y.clone(), options)
        .and_then(|out| out.distance.reduced())
        .unwrap_or_else(|e| panic!("chamfer_distance failed: {e}"));
    let grads = loss.backward();
    let gx = x.grad(&grads).map_or(0.0, |g| g.sum().into_scalar::<f32>());
    let gy = y.grad(&grads).map_or(0.0, |g| g.sum().into_scalar::<f32>());
    gx + gy
}

pub fn bench(run: &dyn Fn(&str) -> bool) {
    let options = ChamferOptions::default();
    for kind in BackendKind::ALL {
        for (b, n) in [(16, 1024), (1, 16384)] {
            let name = format!("chamfer fwd+bwd B{b} {n}x{n} {kind}");
            if run(&name) {
                match autodiff_device(kind, None) {
                    Ok(device) => {
                        let x = cloud(1, b, n, &device).require_grad();
                        let y = cloud(2, b, n, &device).require_grad();
                        let mut sink = 0.0;
                        time_case(&name, 2, 20, 10.0, || sink += step(&x, &y, &options));
                        std::hint::black_box(sink);
                    }
                    Err(e) => println!("{name:<52} skipped: {e}"),
                }
            }
            // Where the time goes: the forward alone, and the neighbour search alone.
            let fwd = format!("chamfer fwd B{b} {n}x{n} {kind}");
            let search = format!("chamfer nn search B{b} {n}x{n} {kind}");
            if !(run(&fwd) || run(&search)) {
                continue;
            }
            let Ok(device) = deformnet::backend::device(kind, None) else { continue };
            let (x, y) = (cloud(1, b, n, &device), cloud(2, b, n, &device));
            if run(&fwd) {
                time_case(&fwd, 2, 20, 5.0, || {
                    let out = chamfer_distance(x.clone(), y.clone(), &options).and_then(|o| o.distance.reduced());
                    std::hint::black_box(out.map(|t| t.into_scalar::<f32>()).ok());
                });
            }
            if run(&search) {
                time_case(&search, 2, 20, 5.0, || {
                    // Both directions, as the Chamfer distance needs.
                    for (q, r) in [(&x, &y), (&y, &x)] {
                        let nn = nearest_neighbors(q.clone(), r.clone(), None, None, ChamferNorm::L2Squared);
                        std::hint::black_box(nn.map(|nn| nn.idx.into_data()).ok());
                    }
                });
            }
        }
    }
}
