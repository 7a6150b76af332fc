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
