//! The DDPM reverse loop over the policy's noise prediction: N samples from one condition, all
//! in one batch per step, noise from the caller's seeded generator (so a stamp and a seed fix
//! the result). A hook sees every step's sample and predicted clean sample; cost guidance
//! (navid_core) plugs in there.

use candle_core::{Device, Tensor};
use navid_core::ddpm::DdpmScheduler;
use rand::RngCore;
use rand_distr::{Distribution, StandardNormal};

use crate::policy::Policy;
use crate::ModelError;

/// What a step hook gets: the timestep just taken, the new sample x_{t-1} (mutable, flat
/// (N, T, 2)) and the clean sample the step predicted.
pub struct StepView<'a> {
    pub t: usize,
    pub sample: &'a mut [f32],
    pub predicted_clean: &'a [f32],
}

fn normal(rng: &mut dyn RngCore, n: usize) -> Vec<f32> {
    (0..n).map(|_| StandardNormal.sample(rng)).collect()
}

/// `n` normalised action samples (flat (n, horizon, 2)) for a (1, D) condition.
pub fn sample_actions(
    policy: &Policy,
    scheduler: &DdpmScheduler,
    condition: &Tensor,
    n: usize,
    horizon: usize,
    rng: &mut dyn RngCore,
    mut hook: impl FnMut(StepView<'_>),
) -> Result<Vec<f32>, ModelError> {
    let device = Device::Cpu;
    let (rows, d) = condition.dims2()?;
    if rows != 1 {
        return Err(ModelError::Config(format!("sampling needs one condition row, got {rows}")));
    }
    let condition = condition.broadcast_as((n, d))?.contiguous()?;
    let len = n * horizon * 2;
    let mut sample = normal(rng, len);
    for &t in scheduler.timesteps() {
        let x = Tensor::from_slice(&sample, (n, horizon, 2), &device)?;
        let ts = Tensor::from_vec(vec![t as f32; n], n, &device)?;
        let eps: Vec<f32> = policy.noise_pred_net.forward(&x, &ts, &condition)?.flatten_all()?.to_vec1()?;
        let noise = normal(rng, len);
        let out = scheduler.step(&eps, t, &sample, &noise)?;
        sample = out.prev_sample;
        hook(StepView { t, sample: &mut sample, predicted_clean: &out.pred_original_sample });
    }
    Ok(sample)
}
