//! Loading weights: a safetensors file whose names may carry a `module.` prefix (checkpoints
//! saved from DataParallel) and NoMaD's orphan `vision_encoder.sa_layer.*` copy, both handled
//! here so that the modules see NoMaD's plain names.

use std::collections::HashMap;
use std::path::Path;

use candle_core::{DType, Device, Tensor};
use candle_nn::VarBuilder;

use crate::config::{model_files, ModelConfig};
use crate::policy::Policy;
use crate::ModelError;

/// Tensors of a safetensors file with `module.` stripped and `sa_layer.*` dropped.
pub fn load_tensors(path: &Path, device: &Device) -> Result<HashMap<String, Tensor>, ModelError> {
    let raw = candle_core::safetensors::load(path, device)
        .map_err(|e| ModelError::Config(format!("{}: {e}", path.display())))?;
    Ok(raw
        .into_iter()
        .map(|(k, v)| (k.strip_prefix("module.").map(str::to_string).unwrap_or(k), v))
        .filter(|(k, _)| !k.starts_with("vision_encoder.sa_layer."))
        .collect())
}

/// A model directory: its config and the policy built from its weights.
pub fn load_policy(path: &Path, device: &Device) -> Result<(ModelConfig, Policy), ModelError> {
    let (yaml, weights) = model_files(path);
    let config = ModelConfig::load(&yaml)?;
    let policy = policy_from_tensors(&config, load_tensors(&weights, device)?, device)?;
    Ok((config, policy))
}

/// The policy `config` describes, built from tensors already loaded (see [`load_tensors`]).
pub fn policy_from_tensors(
    config: &ModelConfig,
    tensors: HashMap<String, Tensor>,
    device: &Device,
) -> Result<Policy, ModelError> {
    Policy::new(config.policy_config()?, VarBuilder::from_tensors(tensors, DType::F32, device))
}

/// Number of parameters in a tensor map.
pub fn parameter_count(tensors: &HashMap<String, Tensor>) -> usize {
    tensors.values().map(|t| t.elem_count()).sum()
}
