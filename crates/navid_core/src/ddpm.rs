//! The DDPM scheduler NoMaD samples with: diffusers' `DDPMScheduler` with
//! `num_train_timesteps = 10`, `beta_schedule = "squaredcos_cap_v2"` (max beta 0.999),
//! `clip_sample = True` (range 1), `prediction_type = "epsilon"`, `variance_type = "fixed_small"`,
//! and as many inference steps as training steps.
//!
//! The scheduler is pure: the caller passes the model's noise prediction and the Gaussian noise
//! for the step (from its own seeded generator), so a sampling run is reproducible.

use serde::{Deserialize, Serialize};

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DdpmError {
    #[error("DDPM config: {0}")]
    Config(String),
    #[error("timestep {t} is not one of this schedule's (0..{steps})")]
    Timestep { t: usize, steps: usize },
    #[error("step inputs differ in length: sample {sample}, prediction {prediction}, noise {noise}")]
    Lengths { sample: usize, prediction: usize, noise: usize },
}

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct DdpmConfig {
    pub num_train_timesteps: usize,
    pub num_inference_steps: usize,
    /// Largest beta of the squared-cosine schedule.
    pub max_beta: f64,
    /// Clip the predicted clean sample to ±this (0: no clipping).
    pub clip_sample_range: f64,
}

impl Default for DdpmConfig {
    /// NoMaD's (`train/config/nomad.yaml`: 10 diffusion iterations).
    fn default() -> Self {
        DdpmConfig { num_train_timesteps: 10, num_inference_steps: 10, max_beta: 0.999, clip_sample_range: 1.0 }
    }
}

/// One reverse step's results: x_{t-1} and the clean sample x_0 predicted on the way.
#[derive(Clone, Debug, PartialEq)]
pub struct StepOutput {
    pub prev_sample: Vec<f32>,
    pub pred_original_sample: Vec<f32>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct DdpmScheduler {
    config: DdpmConfig,
    betas: Vec<f64>,
    alphas_cumprod: Vec<f64>,
    timesteps: Vec<usize>,
    step_ratio: usize,
}

/// diffusers' `betas_for_alpha_bar` with the cosine transform (Nichol & Dhariwal 2021).
fn squaredcos_cap_v2(steps: usize, max_beta: f64) -> Vec<f64> {
    let alpha_bar = |t: f64| ((t + 0.008) / 1.008 * std::f64::consts::FRAC_PI_2).cos().powi(2);
    (0..steps)
        .map(|i| {
            let (t1, t2) = (i as f64 / steps as f64, (i + 1) as f64 / steps as f64);
            (1.0 - alpha_bar(t2) / alpha_bar(t1)).min(max_beta)
        })
        .collect()
}

impl DdpmScheduler {
    pub fn new(config: DdpmConfig) -> Result<DdpmScheduler, DdpmError> {
        let c = &config;
        if c.num_train_timesteps == 0 || c.num_train_timesteps > 10_000 {
            return Err(DdpmError::Config(format!("num_train_timesteps {} must be 1..10000", c.num_train_timesteps)));
        }
        if c.num_inference_steps == 0 || c.num_inference_steps > c.num_train_timesteps {
            return Err(DdpmError::Config(format!(
                "num_inference_steps {} must be 1..num_train_timesteps ({})",
                c.num_inference_steps, c.num_train_timesteps
            )));
        }
        let valid = c.max_beta > 0.0 && c.max_beta < 1.0 && (0.0..=f64::MAX).contains(&c.clip_sample_range);
        if !valid {
            return Err(DdpmError::Config("max_beta must be in (0, 1) and clip_sample_range >= 0".into()));
        }
        let betas = squaredcos_cap_v2(c.num_train_timesteps, c.max_beta);
        let mut alphas_cumprod = Vec::with_capacity(betas.len());
        let mut acc = 1.0;
        for b in &betas {
            acc *= 1.0 - b;
            alphas_cumprod.push(acc);
        }
        // diffusers' "leading" spacing: (0..n) * ratio, reversed.
        let step_ratio = c.num_train_timesteps / c.num_inference_steps;
        let timesteps = (0..c.num_inference_steps).rev().map(|i| i * step_ratio).collect();
        Ok(DdpmScheduler { config, betas, alphas_cumprod, timesteps, step_ratio })
    }

    /// NoMaD's schedule.
    pub fn nomad() -> DdpmScheduler {
        // The default config is valid by construction.
        match DdpmScheduler::new(DdpmConfig::default()) {
            Ok(s) => s,
            Err(e) => unreachable!("default DDPM config: {e}"),
        }
    }

    pub fn config(&self) -> &DdpmConfig {
        &self.config
    }

    pub fn betas(&self) -> &[f64] {
        &self.betas
    }

    pub fn alphas_cumprod(&self) -> &[f64] {
        &self.alphas_cumprod
    }

    /// The reverse process's timesteps, first to last (9, 8, ..., 0 for NoMaD).
    pub fn timesteps(&self) -> &[usize] {
        &self.timesteps
    }

    fn alpha_prod(&self, t: isize) -> f64 {
        if t >= 0 {
            self.alphas_cumprod[t as usize]
        } else {
            1.0
        }
    }

    fn check(&self, t: usize) -> Result<(), DdpmError> {
        if t < self.alphas_cumprod.len() {
            Ok(())
        } else {
            Err(DdpmError::Timestep { t, steps: self.alphas_cumprod.len() })
        }
    }

    /// Standard deviation of the noise added at step `t` (zero at t = 0): the square root of
    /// the fixed-small posterior variance, clamped below at 1e-20 as diffusers does.
    pub fn noise_std(&self, t: usize) -> Result<f64, DdpmError> {
        self.check(t)?;
        if t == 0 {
            return Ok(0.0);
        }
        let prev = t as isize - self.step_ratio as isize;
        let (a_t, a_prev) = (self.alpha_prod(t as isize), self.alpha_prod(prev));
        let beta_t = 1.0 - a_t / a_prev;
        Ok(((1.0 - a_prev) / (1.0 - a_t) * beta_t).max(1e-20).sqrt())
    }

    /// One reverse step from `sample` (x_t) with the model's noise prediction `epsilon` and a
    /// standard-normal `noise` draw (ignored at t = 0).
    pub fn step(&self, epsilon: &[f32], t: usize, sample: &[f32], noise: &[f32]) -> Result<StepOutput, DdpmError> {
        self.check(t)?;
        if epsilon.len() != sample.len() || noise.len() != sample.len() {
            return Err(DdpmError::Lengths { sample: sample.len(), prediction: epsilon.len(), noise: noise.len() });
        }
        let prev = t as isize - self.step_ratio as isize;
        let (a_t, a_prev) = (self.alpha_prod(t as isize), self.alpha_prod(prev));
        let (b_t, b_prev) = (1.0 - a_t, 1.0 - a_prev);
        let alpha_t = a_t / a_prev;
        let beta_t = 1.0 - alpha_t;
        let x0_coeff = a_prev.sqrt() * beta_t / b_t;
        let xt_coeff = alpha_t.sqrt() * b_prev / b_t;
        let std = self.noise_std(t)?;
        let clip = self.config.clip_sample_range;
        let mut prev_sample = Vec::with_capacity(sample.len());
        let mut pred_original_sample = Vec::with_capacity(sample.len());
        for i in 0..sample.len() {
            let (x, e) = (sample[i] as f64, epsilon[i] as f64);
            let mut x0 = (x - b_t.sqrt() * e) / a_t.sqrt();
            if clip > 0.0 {
                x0 = x0.clamp(-clip, clip);
            }
            let mean = x0_coeff * x0 + xt_coeff * x;
            prev_sample.push((mean + std * noise[i] as f64) as f32);
            pred_original_sample.push(x0 as f32);
        }
        Ok(StepOutput { prev_sample, pred_original_sample })
    }

    /// The forward process (training): sqrt(ᾱ_t)·x0 + sqrt(1 − ᾱ_t)·noise.
    pub fn add_noise(&self, original: &[f32], noise: &[f32], t: usize) -> Result<Vec<f32>, DdpmError> {
        self.check(t)?;
        if original.len() != noise.len() {
            return Err(DdpmError::Lengths { sample: original.len(), prediction: original.len(), noise: noise.len() });
        }
        let a = self.alphas_cumprod[t];
        Ok(original
            .iter()
            .zip(noise)
            .map(|(&x, &n)| (a.sqrt() * x as f64 + (1.0 - a).sqrt() * n as f64) as f32)
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nomad_schedule_has_the_published_betas() {
        let s = DdpmScheduler::nomad();
        let b = s.betas();
        assert_eq!(b.len(), 10);
        assert!((b[0] - 0.02791).abs() < 5e-5, "beta_0 = {}", b[0]);
        assert_eq!(b[9], 0.999, "the last beta is capped");
        assert!(b.windows(2).all(|w| w[1] > w[0]), "increasing: {b:?}");
        // diffusers' squaredcos_cap_v2 for 10 steps, to 5 decimals.
        let published = [0.02791, 0.07549, 0.1244, 0.17719, 0.23728, 0.30988, 0.404, 0.537, 0.74383, 0.999];
        for (ours, theirs) in b.iter().zip(published) {
            assert!((ours - theirs).abs() < 5e-6, "{ours} vs {theirs}");
        }
        assert_eq!(s.timesteps(), &[9, 8, 7, 6, 5, 4, 3, 2, 1, 0]);
        // ᾱ_9 = ᾱ_8 · (1 − 0.999): almost pure noise at the start of sampling.
        assert!(s.alphas_cumprod()[9] < 1e-3 * s.alphas_cumprod()[8] + 1e-12);
    }

    #[test]
    fn a_perfect_noise_prediction_recovers_the_clean_sample() {
        let s = DdpmScheduler::nomad();
        let x0 = [0.3f32, -0.7, 0.9, 0.0];
        let eps = [0.5f32, -1.2, 0.1, 2.0];
        let zeros = [0.0f32; 4];
        for t in 0..10 {
            let xt = s.add_noise(&x0, &eps, t).unwrap();
            let out = s.step(&eps, t, &xt, &zeros).unwrap();
            for (a, b) in out.pred_original_sample.iter().zip(x0) {
                assert!((a - b).abs() < 1e-4, "t={t}: {a} vs {b}");
            }
        }
        // At t = 0 the step returns the clean sample itself, with no noise added.
        let xt = s.add_noise(&x0, &eps, 0).unwrap();
        let out = s.step(&eps, 0, &xt, &[9.0; 4]).unwrap();
        for (a, b) in out.prev_sample.iter().zip(x0) {
            assert!((a - b).abs() < 1e-4);
        }
    }

    #[test]
    fn clipping_and_noise_follow_the_config() {
        let s = DdpmScheduler::nomad();
        // A wild prediction is clipped to ±1.
        let out = s.step(&[-50.0], 5, &[0.0], &[0.0]).unwrap();
        assert_eq!(out.pred_original_sample, vec![1.0]);
        // The added noise is noise_std(t) · noise.
        let a = s.step(&[0.1], 5, &[0.2], &[0.0]).unwrap().prev_sample[0];
        let b = s.step(&[0.1], 5, &[0.2], &[1.0]).unwrap().prev_sample[0];
        assert!(((b - a) as f64 - s.noise_std(5).unwrap()).abs() < 1e-6);
        assert_eq!(s.noise_std(0).unwrap(), 0.0);
        assert!(matches!(s.step(&[0.0], 10, &[0.0], &[0.0]), Err(DdpmError::Timestep { .. })));
        assert!(matches!(s.step(&[0.0, 1.0], 3, &[0.0], &[0.0]), Err(DdpmError::Lengths { .. })));
        assert!(DdpmScheduler::new(DdpmConfig { num_inference_steps: 20, ..DdpmConfig::default() }).is_err());
    }
}
