//! The DDPM reverse loop over the policy's noise prediction: N samples from one condition, all
//! in one batch per step, noise from the caller's seeded generator (so a stamp and a seed fix
//! the result). A hook sees every step's sample and predicted clean sample; cost guidance
//! (navid_core) plugs in there.

use candle_core::{Device, Tensor};
use navid_core::ddpm::DdpmScheduler;
use rand::RngCore;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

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
    let len = n * horizon * 2;
    let chunks = sample_chunks(n);
    let conditions: Vec<Tensor> =
        chunks.iter().map(|r| condition.broadcast_as((r.len(), d))?.contiguous()).collect::<Result<_, _>>()?;
    let mut sample = normal(rng, len);
    for &t in scheduler.timesteps() {
        let eps = noise_prediction(policy, &sample, t, &chunks, &conditions, horizon, &device)?;
        let noise = normal(rng, len);
        let out = scheduler.step(&eps, t, &sample, &noise)?;
        sample = out.prev_sample;
        hook(StepView { t, sample: &mut sample, predicted_clean: &out.pred_original_sample });
    }
    Ok(sample)
}

/// How many samples one network forward takes at most. The UNet's layers are too small for a
/// matrix product to gain from two threads ([`crate::cpu`]), so the batch is split into chunks
/// that run side by side on rayon's pool instead. The split is fixed, not taken from the core
/// count, so every machine computes the same products.
pub const SAMPLES_PER_FORWARD: usize = 4;

fn sample_chunks(n: usize) -> Vec<std::ops::Range<usize>> {
    (0..n).step_by(SAMPLES_PER_FORWARD).map(|s| s..(s + SAMPLES_PER_FORWARD).min(n)).collect()
}

/// ε for every sample at step `t` (flat, in sample order), the chunks evaluated in parallel.
fn noise_prediction(
    policy: &Policy,
    sample: &[f32],
    t: usize,
    chunks: &[std::ops::Range<usize>],
    conditions: &[Tensor],
    horizon: usize,
    device: &Device,
) -> Result<Vec<f32>, ModelError> {
    let per = horizon * 2;
    let forward = |(range, condition): (&std::ops::Range<usize>, &Tensor)| -> Result<Vec<f32>, ModelError> {
        let b = range.len();
        let x = Tensor::from_slice(&sample[range.start * per..range.end * per], (b, horizon, 2), device)?;
        let ts = Tensor::from_vec(vec![t as f32; b], b, device)?;
        Ok(policy.noise_pred_net.forward(&x, &ts, condition)?.flatten_all()?.to_vec1()?)
    };
    let parts: Vec<Result<Vec<f32>, ModelError>> = chunks.par_iter().zip(conditions.par_iter()).map(forward).collect();
    let mut eps = Vec::with_capacity(sample.len());
    for part in parts {
        eps.extend(part?);
    }
    Ok(eps)
}
