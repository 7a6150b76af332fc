//! `navid bench model`: the network work of one planning cycle in candle — encode once (4
//! observations + goal), 10 UNet steps at batch N, the distance head — as medians over repeats.
//! `python -m navid_training.bench` times the same work in PyTorch; `scripts/bench_model`
//! prints both side by side.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use candle_core::{Device, Tensor};
use navid_model::load_policy;
use serde::Serialize;

use crate::bench::quantile;

#[derive(Serialize, Debug)]
pub struct ModelBench {
    pub implementation: String,
    pub model: String,
    pub parameters: usize,
    pub samples: usize,
    pub threads: usize,
    pub flush_to_zero: bool,
    pub encode_ms: f64,
    pub unet_steps_ms: f64,
    pub distance_ms: f64,
    pub cycle_ms: f64,
}

fn wave(dims: &[usize], rate: f32) -> Result<Tensor> {
    let n: usize = dims.iter().product();
    Ok(Tensor::from_vec((0..n).map(|i| (i as f32 * rate).sin()).collect::<Vec<f32>>(), dims, &Device::Cpu)?)
}

pub fn bench_model(model: &Path, samples: usize, repeats: usize, flush_to_zero: bool) -> Result<ModelBench> {
    if flush_to_zero {
        navid_model::denormals::flush_denormals();
    }
    let device = Device::Cpu;
    let (config, policy) = load_policy(model, &device).with_context(|| format!("loading {}", model.display()))?;
    let weights = navid_model::config::model_files(model).1;
    let mut tensors = navid_model::load_tensors(&weights, &device)?;
    tensors.retain(|name, _| !name.ends_with("pos_enc")); // a stored buffer, not a parameter
    let parameters = navid_model::parameter_count(&tensors);
    let [w, h] = config.image_size;
    let ctx = config.context_size;
    let obs = wave(&[1, 3 * (ctx + 1), h, w], 0.0137)?;
    let goal = wave(&[1, 3, h, w], 0.0091)?;
    let noise = wave(&[samples, config.trajectory_length, 2], 0.77)?;
    let scheduler = navid_core::DdpmScheduler::nomad();
    let (mut enc, mut unet, mut dist, mut total) = (vec![], vec![], vec![], vec![]);
    for r in 0..repeats + 2 {
        let t0 = Instant::now();
        let condition = policy.encode(&obs, &goal, &[false])?;
        let t1 = Instant::now();
        let cond = condition.broadcast_as((samples, condition.dim(1)?))?.contiguous()?;
        let mut x = noise.clone();
        for &t in scheduler.timesteps() {
            let ts = Tensor::from_vec(vec![t as f32; samples], samples, &device)?;
            let eps = policy.noise_pred_net.forward(&x, &ts, &cond)?;
            // The scheduler's arithmetic is negligible; a fixed blend keeps the input moving.
            x = ((x * 0.9)? + (eps * 0.1)?)?;
        }
        x.flatten_all()?.to_vec1::<f32>()?;
        let t2 = Instant::now();
        policy.dist_pred_net.forward(&condition)?.flatten_all()?.to_vec1::<f32>()?;
        let t3 = Instant::now();
        if r >= 2 {
            enc.push((t1 - t0).as_secs_f64() * 1e3);
            unet.push((t2 - t1).as_secs_f64() * 1e3);
            dist.push((t3 - t2).as_secs_f64() * 1e3);
            total.push((t3 - t0).as_secs_f64() * 1e3);
        }
    }
    Ok(ModelBench {
        implementation: "candle".into(),
        model: config.name,
        parameters,
        samples,
        threads: rayon::current_num_threads(),
        flush_to_zero,
        encode_ms: quantile(&enc, 0.5),
        unet_steps_ms: quantile(&unet, 0.5),
        distance_ms: quantile(&dist, 0.5),
        cycle_ms: quantile(&total, 0.5),
    })
}
