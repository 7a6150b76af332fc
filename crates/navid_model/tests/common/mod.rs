//! Helpers shared by the golden tests.
#![allow(dead_code)]

use std::collections::HashMap;

use candle_core::{Device, Tensor};

/// The tensors of `tests/fixtures/<name>`.
pub fn fixture(name: &str) -> HashMap<String, Tensor> {
    let path = format!("{}/tests/fixtures/{name}", env!("CARGO_MANIFEST_DIR"));
    candle_core::safetensors::load(&path, &Device::Cpu).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// One tensor of a fixture, by name.
pub fn get(tensors: &HashMap<String, Tensor>, name: &str) -> Tensor {
    tensors.get(name).unwrap_or_else(|| panic!("fixture has no tensor {name}")).clone()
}

/// Largest absolute element-wise difference.
pub fn max_diff(a: &Tensor, b: &Tensor) -> f32 {
    (a - b).unwrap().abs().unwrap().flatten_all().unwrap().max(0).unwrap().to_scalar::<f32>().unwrap()
}

/// Weights from the closed formula of `tests/fixtures/generate_formula_fixture.py`, produced on
/// request for whatever names and shapes the network asks for.
pub struct FormulaWeights;

pub fn formula(name: &str, dims: &[usize]) -> Vec<f32> {
    let n: usize = dims.iter().product();
    let phase = (name.bytes().map(u64::from).sum::<u64>() % 1000) as f64 * 0.006283 + name.len() as f64 * 0.1;
    let fan_in_scale = if dims.len() > 1 { (3.0 / (n / dims[0]) as f64).sqrt() } else { 0.0 };
    (0..n)
        .map(|i| {
            let v = (i as f64 * 0.618 + phase).sin();
            let w = match (dims.len(), name.ends_with("weight")) {
                (1, true) => 1.0 + 0.1 * v,
                (1, false) => 0.1 * v,
                _ => v * fan_in_scale,
            };
            w as f32
        })
        .collect()
}

impl candle_nn::var_builder::SimpleBackend for FormulaWeights {
    fn get(
        &self,
        s: candle_core::Shape,
        name: &str,
        _: candle_nn::Init,
        dtype: candle_core::DType,
        dev: &Device,
    ) -> candle_core::Result<Tensor> {
        Tensor::from_vec(formula(name, s.dims()), s, dev)?.to_dtype(dtype)
    }

    fn get_unchecked(&self, name: &str, _: candle_core::DType, _: &Device) -> candle_core::Result<Tensor> {
        Err(candle_core::Error::Msg(format!("formula weights need a shape for {name}")))
    }

    fn contains_tensor(&self, _: &str) -> bool {
        true
    }
}

/// sin(rate i + offset) * amplitude over the flattened shape (the fixture's `wave`).
pub fn wave(dims: &[usize], rate: f64, offset: f64, amplitude: f64) -> Tensor {
    let n: usize = dims.iter().product();
    let v: Vec<f32> = (0..n).map(|i| ((i as f64 * rate + offset).sin() * amplitude) as f32).collect();
    Tensor::from_vec(v, dims, &Device::Cpu).unwrap()
}

/// The reduced policy of `policy_golden.safetensors` (generate_policy_fixture.py).
pub fn small_policy_config() -> navid_model::PolicyConfig {
    navid_model::PolicyConfig {
        context: navid_model::ContextConfig { d_model: 32, heads: 4, layers: 1, ff_dim: 128, context_size: 3 },
        unet: navid_model::UnetConfig {
            global_cond_dim: 32,
            diffusion_step_embed_dim: 32,
            down_dims: vec![16, 32, 64],
            ..navid_model::UnetConfig::nomad()
        },
        encoder: navid_model::EncoderConfig::SmallCnn { widths: vec![8, 16, 16, 32] },
        groups: 8,
        point_goal: None,
    }
}

/// A planner over the bundled model (`models/navid_default`).
pub fn bundled_planner(config: navid_model::planner::PlannerConfig) -> navid_model::planner::Planner {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/navid_default");
    let (model, policy) = navid_model::load_policy(&dir, &Device::Cpu).expect("bundled model loads");
    navid_model::planner::Planner::new(model, policy, config).expect("planner")
}
