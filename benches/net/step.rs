//! One timed training step (forward, Chamfer loss, backward, Adam with the paper's betas),
//! shared by `benches/net.rs` and `examples/refnet_timing.rs` (both include `timing` too).

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::{Device, Tensor};
use deformnet::model::chamfer_deformation_loss;
use deformnet::ops::ffd::FfdBasis;

/// A training step's inputs.
pub struct StepInputs<'a> {
    pub image: Tensor<4>,
    pub voxels: Tensor<5>,
    pub basis: &'a FfdBasis,
    pub target: Tensor<3>,
}

/// Times the step from `net`, each sample continuing from the last one's weights; `forward`
/// maps (images, voxels) to lattice offsets; `(warm-up, samples, budget in s)` as
/// `timing::time_case` takes them.
pub fn time_training_step<M: Module>(
    name: &str,
    net: M,
    forward: impl Fn(&M, Tensor<4>, Tensor<5>) -> Tensor<5>,
    inputs: &StepInputs,
    device: &Device,
    (warmup, samples, budget): (usize, usize, f64),
) -> deformnet::Result<()> {
    let mut optimizer = AdamConfig::new().with_beta_1(0.95).with_epsilon(1e-8).init();
    let mut model = Some(net);
    let mut failed = None;
    crate::timing::time_case(name, warmup, samples, budget, || {
        let m = model.take().expect("the model is put back after every step");
        let offsets = forward(&m, inputs.image.clone(), inputs.voxels.clone());
        match chamfer_deformation_loss(offsets, inputs.basis, inputs.target.clone()) {
            Ok(out) => {
                let grads = GradientsParams::from_grads(out.loss.backward(), &m);
                let m = optimizer.step(5e-4, m, grads);
                // Wait for the update (an asynchronous device would defer it to the next step).
                if let Err(e) = device.sync() {
                    eprintln!("{name}: sync failed: {e:?}");
                }
                model = Some(m);
            }
            Err(e) => {
                failed = Some(e);
                model = Some(m);
            }
        }
    });
    failed.map_or(Ok(()), Err)
}
