//! A model directory (`model.yaml` + `model.safetensors`) loads with `module.` prefixes stripped
//! and NoMaD's orphan `sa_layer.*` ignored, and gives the golden outputs.

mod common;

use std::collections::HashMap;

use candle_core::{Device, Tensor};
use navid_model::{load_policy, ModelConfig};

const YAML: &str = r#"
name: golden
image_size: [32, 32]
context_size: 3
trajectory_length: 8
encoder: {kind: small_cnn, widths: [8, 16, 16, 32]}
d_model: 32
heads: 4
layers: 1
ff_dim: 128
groups: 8
unet: {step_embed_dim: 32, down_dims: [16, 32, 64], kernel_size: 3}
action_stats: {min: [-2.5, -4.0], max: [5.0, 4.0]}
metric_waypoint_spacing_m: 0.25
normalisation: {mean: [0.485, 0.456, 0.406], std: [0.229, 0.224, 0.225]}
"#;

#[test]
fn a_model_directory_loads_like_a_dataparallel_nomad_checkpoint() {
    let dev = Device::Cpu;
    let all = common::fixture("policy_golden.safetensors");
    let mut weights: HashMap<String, Tensor> = all
        .iter()
        .filter_map(|(k, v)| k.strip_prefix("weights.").map(|n| (format!("module.{n}"), v.clone())))
        .collect();
    // NoMaD checkpoints also hold the unused template layer.
    weights.insert(
        "module.vision_encoder.sa_layer.linear1.weight".into(),
        Tensor::zeros((3, 3), candle_core::DType::F32, &dev).unwrap(),
    );
    let dir = tempfile::tempdir().unwrap();
    candle_core::safetensors::save(&weights, dir.path().join("model.safetensors")).unwrap();
    std::fs::write(dir.path().join("model.yaml"), YAML).unwrap();

    let (config, policy) = load_policy(dir.path(), &dev).unwrap();
    assert_eq!(config.name, "golden");
    let condition = policy.encode(&all["input.obs"], &all["input.goal"], &[false, true]).unwrap();
    assert!(common::max_diff(&condition, &all["output.condition"]) < 1e-4);
}

#[test]
fn config_errors_are_clear() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("model.yaml");
    std::fs::write(&path, YAML.replace("d_model: 32", "d_modle: 32")).unwrap();
    let e = ModelConfig::load(&path).unwrap_err().to_string();
    assert!(e.contains("model.yaml") && e.contains("d_modle"), "{e}");
    std::fs::write(&path, YAML).unwrap();
    let e = load_policy(dir.path(), &Device::Cpu).err().unwrap().to_string();
    assert!(e.contains("model.safetensors"), "a missing weights file is named: {e}");
}

#[test]
fn weights_of_another_architecture_name_the_missing_tensor() {
    let dir = tempfile::tempdir().unwrap();
    let all = common::fixture("policy_golden.safetensors");
    let weights: HashMap<String, Tensor> =
        all.iter().filter_map(|(k, v)| k.strip_prefix("weights.").map(|n| (n.to_string(), v.clone()))).collect();
    candle_core::safetensors::save(&weights, dir.path().join("model.safetensors")).unwrap();
    let efficientnet = YAML.replace("{kind: small_cnn, widths: [8, 16, 16, 32]}", "{kind: efficientnet_b0}");
    std::fs::write(dir.path().join("model.yaml"), efficientnet).unwrap();
    let e = load_policy(dir.path(), &Device::Cpu).err().unwrap().to_string();
    assert!(e.contains("vision_encoder.obs_encoder._conv_stem.weight"), "{e}");
    std::fs::write(dir.path().join("model.yaml"), YAML.replace("layers: 1", "layers: 2")).unwrap();
    let e = load_policy(dir.path(), &Device::Cpu).err().unwrap().to_string();
    assert!(e.contains("sa_encoder.layers.1"), "{e}");
    std::fs::write(dir.path().join("model.yaml"), YAML.replace("ff_dim: 128", "ff_dim: 64")).unwrap();
    let e = load_policy(dir.path(), &Device::Cpu).err().unwrap().to_string();
    assert!(e.contains("shape") && e.contains("linear1"), "a mis-shaped tensor is named: {e}");
}
