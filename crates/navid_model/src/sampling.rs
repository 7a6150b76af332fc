//! The DDPM reverse loop over the policy's noise prediction: N samples from one condition, all
//! in one batch per step, noise from the caller's seeded generator (so a stamp and a seed fix
//! the result). A hook sees every step's sample and predicted clean sample; cost guidance
//! (navid_core) plugs in there. With a [`Conditioning::classifier_free`] condition the noise
//! prediction is classifier-free guided toward the goal (Ho & Salimans 2022): the network is
//! trained with the goal masked half of the time, so it predicts both ε(goal) and ε(masked), and
//! ε = ε(masked) + w·(ε(goal) − ε(masked)) with w > 1 follows the goal more strongly.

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

/// What the noise prediction is conditioned on: a (1, D) condition and, for classifier-free goal
/// guidance, the same observation's goal-masked condition with the weight w on the difference.
#[derive(Clone, Copy)]
pub struct Conditioning<'a> {
    pub condition: &'a Tensor,
    pub masked: Option<(&'a Tensor, f32)>,
}

impl<'a> Conditioning<'a> {
    /// ε(masked) + w·(ε(condition) − ε(masked)); w = 1 is the plain condition and skips the
    /// masked forward passes.
    pub fn classifier_free(condition: &'a Tensor, masked: &'a Tensor, weight: f32) -> Conditioning<'a> {
        let masked = (weight != 1.0).then_some((masked, weight));
        Conditioning { condition, masked }
    }
}

impl<'a> From<&'a Tensor> for Conditioning<'a> {
    fn from(condition: &'a Tensor) -> Self {
        Conditioning { condition, masked: None }
    }
}

/// `n` normalised action samples (flat (n, horizon, 2)) for a (1, D) condition.
pub fn sample_actions<'a>(
    policy: &Policy,
    scheduler: &DdpmScheduler,
    condition: impl Into<Conditioning<'a>>,
    n: usize,
    horizon: usize,
    rng: &mut dyn RngCore,
    mut hook: impl FnMut(StepView<'_>),
) -> Result<Vec<f32>, ModelError> {
    let (sample, _) = denoise(policy, scheduler, condition.into(), n, horizon, rng, false, |step| {
        hook(step);
        false
    })?;
    Ok(sample)
}

/// Like [`sample_actions`], and also the unguided twin: the same noise denoised with no hook,
/// bit for bit what `sample_actions` with a no-op hook and the same seed gives. `hook` returns
/// whether it changed the sample. Until it first does, both chains are one, so the twin costs
/// only the steps after guidance starts (nothing when guidance is off), and its chunks run in
/// the same parallel batch as the guided ones.
pub fn sample_actions_with_unguided_twin<'a>(
    policy: &Policy,
    scheduler: &DdpmScheduler,
    condition: impl Into<Conditioning<'a>>,
    n: usize,
    horizon: usize,
    rng: &mut dyn RngCore,
    hook: impl FnMut(StepView<'_>) -> bool,
) -> Result<(Vec<f32>, Vec<f32>), ModelError> {
    let (sample, twin) = denoise(policy, scheduler, condition.into(), n, horizon, rng, true, hook)?;
    let twin = twin.unwrap_or_else(|| sample.clone());
    Ok((sample, twin))
}

/// The reverse loop. With `want_twin`, the sample before the first step whose hook changed it
/// becomes the twin, which then takes every later step with the same noise and no hook.
#[allow(clippy::too_many_arguments)]
fn denoise(
    policy: &Policy,
    scheduler: &DdpmScheduler,
    conditioning: Conditioning<'_>,
    n: usize,
    horizon: usize,
    rng: &mut dyn RngCore,
    want_twin: bool,
    mut hook: impl FnMut(StepView<'_>) -> bool,
) -> Result<(Vec<f32>, Option<Vec<f32>>), ModelError> {
    let device = Device::Cpu;
    let len = n * horizon * 2;
    let chunks = sample_chunks(n);
    let per_chunk = |condition: &Tensor| -> Result<Vec<Tensor>, ModelError> {
        let (rows, d) = condition.dims2()?;
        if rows != 1 {
            return Err(ModelError::Config(format!("sampling needs one condition row, got {rows}")));
        }
        Ok(chunks.iter().map(|r| condition.broadcast_as((r.len(), d))?.contiguous()).collect::<Result<_, _>>()?)
    };
    let mut conditions = per_chunk(conditioning.condition)?;
    // The masked condition's chunks follow the goal's: one parallel batch evaluates both.
    let weight = match conditioning.masked {
        Some((masked, w)) => {
            conditions.extend(per_chunk(masked)?);
            Some(w)
        }
        None => None,
    };
    let mut sample = normal(rng, len);
    let mut twin: Option<Vec<f32>> = None;
    for &t in scheduler.timesteps() {
        let chains: Vec<&[f32]> = std::iter::once(sample.as_slice()).chain(twin.as_deref()).collect();
        let mut eps = noise_prediction(policy, &chains, t, &chunks, &conditions, horizon, &device)?;
        if let Some(w) = weight {
            eps = eps.into_iter().map(|e| classifier_free(&e, w)).collect();
        }
        let noise = normal(rng, len);
        if let (Some(x), Some(e)) = (twin.as_mut(), eps.get(1)) {
            *x = scheduler.step(e, t, x, &noise)?.prev_sample;
        }
        let out = scheduler.step(&eps.swap_remove(0), t, &sample, &noise)?;
        sample = out.prev_sample;
        let before = (want_twin && twin.is_none()).then(|| sample.clone());
        let changed = hook(StepView { t, sample: &mut sample, predicted_clean: &out.pred_original_sample });
        if changed && twin.is_none() {
            twin = before;
        }
    }
    Ok((sample, twin))
}

/// How many samples one network forward takes at most. The UNet's layers are too small for a
/// matrix product to gain from two threads ([`crate::cpu`]), so the batch is split into chunks
/// that run side by side on rayon's pool instead. The split is fixed, not taken from the core
/// count, so every machine computes the same products.
pub const SAMPLES_PER_FORWARD: usize = 4;

fn sample_chunks(n: usize) -> Vec<std::ops::Range<usize>> {
    (0..n).step_by(SAMPLES_PER_FORWARD).map(|s| s..(s + SAMPLES_PER_FORWARD).min(n)).collect()
}

/// ε(masked) + w·(ε(goal) − ε(masked)) from a chain's ε under both conditions (the goal's first
/// half, the masked second).
fn classifier_free(both: &[f32], w: f32) -> Vec<f32> {
    let (goal, masked) = both.split_at(both.len() / 2);
    goal.iter().zip(masked).map(|(g, m)| m + w * (g - m)).collect()
}

/// ε for every sample of each chain at step `t` under each condition set (flat, in sample order,
/// one vector per chain: all samples under the first set of chunk conditions, then all under the
/// second when there is one), all chunks of all chains evaluated in parallel. A chunk's product
/// does not depend on what else runs beside it, so a chain's ε is the same alone or with a twin.
fn noise_prediction(
    policy: &Policy,
    chains: &[&[f32]],
    t: usize,
    chunks: &[std::ops::Range<usize>],
    conditions: &[Tensor],
    horizon: usize,
    device: &Device,
) -> Result<Vec<Vec<f32>>, ModelError> {
    let per = horizon * 2;
    let jobs: Vec<(&[f32], &std::ops::Range<usize>, &Tensor)> = chains
        .iter()
        .flat_map(|sample| {
            chunks.iter().cycle().zip(conditions).map(move |(range, condition)| (*sample, range, condition))
        })
        .collect();
    let forward =
        |&(sample, range, condition): &(&[f32], &std::ops::Range<usize>, &Tensor)| -> Result<Vec<f32>, ModelError> {
            let b = range.len();
            let x = Tensor::from_slice(&sample[range.start * per..range.end * per], (b, horizon, 2), device)?;
            let ts = Tensor::from_vec(vec![t as f32; b], b, device)?;
            Ok(policy.noise_pred_net.forward(&x, &ts, condition)?.flatten_all()?.to_vec1()?)
        };
    let parts: Vec<Result<Vec<f32>, ModelError>> = jobs.par_iter().map(forward).collect();
    let mut parts = parts.into_iter();
    let mut out = Vec::with_capacity(chains.len());
    for sample in chains {
        let mut eps = Vec::with_capacity(sample.len());
        for part in parts.by_ref().take(conditions.len()) {
            eps.extend(part?);
        }
        out.push(eps);
    }
    Ok(out)
}
