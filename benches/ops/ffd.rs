//! FFD benchmarks. References (PyTorch 2.15 CPU, tests/refdata/README.md, median ms):
//! B16x1024 fwd+bwd with the basis precomputed 0.86 (our target <= 0.9 on CPU), basis built
//! every call 3.8; 1x16384 precomputed 0.92; 1x1,000,000 precomputed 190.

use burn::tensor::{Device, Tensor, TensorData};
use deformnet::backend::{self, BackendKind};
use deformnet::geometry::{FfdLattice, Vec3};
use deformnet::ops::ffd::FfdBasis;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::timing::time_case;

struct Case {
    templates: Vec<Vec<Vec3>>,
    offsets: Vec<f32>,
    upstream: Vec<f32>,
}

impl Case {
    fn new(b: usize, n: usize, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let templates =
            (0..b).map(|_| (0..n).map(|_| [0; 3].map(|_| rng.random_range(0.0..1.0f32))).collect()).collect();
        let offsets = (0..b * 64 * 3).map(|_| rng.random_range(-0.1..0.1f32)).collect();
        let upstream = (0..b * n * 3).map(|_| rng.random_range(-1.0..1.0f32)).collect();
        Case { templates, offsets, upstream }
    }

    fn dims(&self) -> (usize, usize) {
        (self.templates.len(), self.templates[0].len())
    }

    fn basis(&self, device: &Device) -> FfdBasis {
        let refs: Vec<&[Vec3]> = self.templates.iter().map(|t| t.as_slice()).collect();
        FfdBasis::from_templates(&refs, [3, 3, 3], device).expect("random templates have a non-flat box")
    }

    /// One training-style step: offsets in, `L = sum(G * p')`, gradient w.r.t. the offsets read back.
    fn fwd_bwd(&self, basis: &FfdBasis, device: &Device) {
        let (b, n) = self.dims();
        let d = Tensor::<5>::from_data(TensorData::new(self.offsets.clone(), [b, 4, 4, 4, 3]), device).require_grad();
        let g = Tensor::<3>::from_data(TensorData::new(self.upstream.clone(), [b, n, 3]), device);
        let out = basis.deform_grid(d.clone()).expect("shapes match");
        let grads = (out * g).sum().backward();
        let grad = d.grad(&grads).expect("offsets are tracked");
        std::hint::black_box(grad.into_data());
    }
}

pub fn bench(run: &dyn Fn(&str) -> bool) {
    let small = Case::new(16, 1024, 1);
    let large = Case::new(1, 16384, 2);

    for (label, case) in [("B16x1024", &small), ("1x16384", &large)] {
        let name = format!("ffd basis build {label} (cpu, f64 -> f32)");
        if run(&name) {
            time_case(&name, 3, 50, 5.0, || {
                for t in &case.templates {
                    let lattice = FfdLattice::from_points(t, [3, 3, 3]).expect("non-flat box");
                    std::hint::black_box(lattice.basis(t).expect("finite points"));
                }
            });
        }
    }

    for kind in BackendKind::ALL {
        let names = [
            format!("ffd B16x1024 fwd+bwd, basis precomputed [{kind}]"),
            format!("ffd 1x16384 fwd+bwd, basis precomputed [{kind}]"),
            format!("ffd B16x1024 fwd+bwd, basis every call [{kind}]"),
        ];
        if !names.iter().any(|n| run(n)) {
            continue;
        }
        let device = match backend::autodiff_device(kind, None) {
            Ok(d) => d,
            Err(e) => {
                println!("ffd [{kind}]: skipped: {e}");
                continue;
            }
        };
        for (name, case) in [(&names[0], &small), (&names[1], &large)] {
            if run(name) {
                let basis = case.basis(&device);
                time_case(name, 5, 200, 5.0, || case.fwd_bwd(&basis, &device));
            }
        }
        if run(&names[2]) {
            time_case(&names[2], 3, 100, 5.0, || small.fwd_bwd(&small.basis(&device), &device));
        }
    }

    let name = "ffd 1x1000000 fwd+bwd, basis precomputed [flex]";
    if run(name) {
        let device = Device::flex().autodiff();
        let huge = Case::new(1, 1_000_000, 3);
        let basis = huge.basis(&device);
        time_case(name, 1, 10, 10.0, || huge.fwd_bwd(&basis, &device));
    }
}
