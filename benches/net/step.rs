//! One timed training step (forward, the training loss, backward, Adam), with the loss and the
//! optimizer of `DeformTrainConfig::paper`, so that a change to either is timed; shared by
//! `benches/net.rs` and `benches/net_parts.rs` (both include `timing` too).

use burn::module::Module;
use burn::optim::GradientsParams;
use burn::tensor::{Device, Tensor};
use deformnet::model::DeformNetConfig;
use deformnet::ops::ffd::FfdBasis;
use deformnet::train::deformnet::{DeformTrainConfig, TemplateChoice};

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
    // The paper's training settings; the network config only sets the lattice the regularizer
    // is scaled for, 4 x 4 x 4 like every network timed here.
    let config = DeformTrainConfig::paper(DeformNetConfig::small(), TemplateChoice::RandomSameCategory, 1);
    let loss = config.training_loss()?;
    let rate = config.learning_rate;
    let mut optimizer = config.optimizer();
    let mut model = Some(net);
    let mut failed = None;
    crate::timing::time_case(name, warmup, samples, budget, || {
        let m = model.take().expect("the model is put back after every step");
        let offsets = forward(&m, inputs.image.clone(), inputs.voxels.clone());
        let terms = inputs
            .basis
            .deform_grid(offsets.clone())
            .and_then(|points| loss.forward(points, offsets, inputs.target.clone(), None));
        match terms {
            Ok(terms) => {
                let grads = GradientsParams::from_grads(terms.total.backward(), &m);
                let m = optimizer.step(rate, m, grads);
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
