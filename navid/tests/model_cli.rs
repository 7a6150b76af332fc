//! `navid model info` through the real binary on a model directory.

use std::collections::HashMap;
use std::process::Command;

#[test]
fn model_info_reports_config_and_parameters() {
    let dev = candle_core::Device::Cpu;
    let fixture =
        concat!(env!("CARGO_MANIFEST_DIR"), "/../crates/navid_model/tests/fixtures/policy_golden.safetensors");
    let all = candle_core::safetensors::load(fixture, &dev).unwrap();
    let weights: HashMap<String, candle_core::Tensor> =
        all.iter().filter_map(|(k, v)| k.strip_prefix("weights.").map(|n| (n.to_string(), v.clone()))).collect();
    let total: usize = weights.values().map(|t| t.elem_count()).sum();
    let dir = tempfile::tempdir().unwrap();
    candle_core::safetensors::save(&weights, dir.path().join("model.safetensors")).unwrap();
    let yaml = "name: tiny\nimage_size: [32, 32]\ncontext_size: 3\ntrajectory_length: 8\nencoder: {kind: small_cnn, widths: [8, 16, 16, 32]}\nd_model: 32\nheads: 4\nlayers: 1\nff_dim: 128\ngroups: 8\nunet: {step_embed_dim: 32, down_dims: [16, 32, 64], kernel_size: 3}\naction_stats: {min: [-2.5, -4.0], max: [5.0, 4.0]}\nmetric_waypoint_spacing_m: 0.25\nnormalisation: {mean: [0.485, 0.456, 0.406], std: [0.229, 0.224, 0.225]}\n";
    std::fs::write(dir.path().join("model.yaml"), yaml).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_navid")).args(["model", "info"]).arg(dir.path()).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("model:      tiny") && text.contains(&format!("{total} parameters")), "{text}");
    assert!(text.contains("noise_pred_net") && text.contains("network:    builds"), "{text}");

    // `navid model run` reproduces PyTorch's outputs from the fixture's inputs.
    let inputs: HashMap<String, candle_core::Tensor> = ["obs", "goal", "goal_mask", "sample", "timestep"]
        .iter()
        .map(|n| (n.to_string(), all[&format!("input.{n}")].clone()))
        .collect();
    candle_core::safetensors::save(&inputs, dir.path().join("in.safetensors")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_navid"))
        .args(["model", "run"])
        .arg(dir.path())
        .arg("--inputs")
        .arg(dir.path().join("in.safetensors"))
        .arg("--out")
        .arg(dir.path().join("out.safetensors"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let got = candle_core::safetensors::load(dir.path().join("out.safetensors"), &dev).unwrap();
    for name in ["condition", "noise", "distance"] {
        let d = (&got[name] - &all[&format!("output.{name}")])
            .unwrap()
            .abs()
            .unwrap()
            .flatten_all()
            .unwrap()
            .max(0)
            .unwrap();
        assert!(d.to_scalar::<f32>().unwrap() < 1e-4, "{name}");
    }

    // Weights that do not fit the config: the failing tensor is named.
    std::fs::write(dir.path().join("model.yaml"), yaml.replace("d_model: 32", "d_model: 64")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_navid")).args(["model", "info"]).arg(dir.path()).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("shape"), "{}", String::from_utf8_lossy(&out.stderr));
}
