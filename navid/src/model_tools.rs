//! `navid model ...`: look into model directories (`model.yaml` + `model.safetensors`).

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result};
use navid_model::config::model_files;
use navid_model::{load_policy, load_tensors, parameter_count, policy_from_tensors, ModelConfig};

/// A text summary: config, parameters per top-level module, and whether the network builds.
pub fn info(path: &Path) -> Result<String> {
    let (yaml, weights) = model_files(path);
    let config = ModelConfig::load(&yaml)?;
    let device = candle_core::Device::Cpu;
    let tensors = load_tensors(&weights, &device)?;
    let mut per_module: BTreeMap<String, usize> = BTreeMap::new();
    for (name, t) in &tensors {
        let top = name.split('.').next().unwrap_or("").to_string();
        *per_module.entry(top).or_default() += t.elem_count();
    }
    let mut out = format!(
        "model:      {}\nweights:    {} ({} tensors, {} parameters)\nimage:      {}x{}, context {} (+ goal), {} waypoints x {} m\nencoder:    {:?}\ntransformer: d {}, {} heads, {} layers, feed-forward {}\nunet:       step embedding {}, down dims {:?}, kernel {}\n",
        config.name,
        weights.display(),
        tensors.len(),
        parameter_count(&tensors),
        config.image_size[0],
        config.image_size[1],
        config.context_size,
        config.trajectory_length,
        config.metric_waypoint_spacing_m,
        config.encoder,
        config.d_model,
        config.heads,
        config.layers,
        config.ff_dim,
        config.unet.step_embed_dim,
        config.unet.down_dims,
        config.unet.kernel_size,
    );
    out.push_str(&match &config.point_goal {
        Some(pg) => format!("point goal: MLP of width {} into the goal token, range {} m\n", pg.hidden, pg.range_m),
        None => "point goal: none (point goals are masked; guidance alone pulls)\n".to_string(),
    });
    for (module, count) in &per_module {
        out.push_str(&format!("  {module:<16} {count} parameters\n"));
    }
    policy_from_tensors(&config, tensors, &device)
        .with_context(|| format!("building the network from {}", weights.display()))?;
    out.push_str("network:    builds from these weights\n");
    Ok(out)
}

/// Run the network once on named inputs and write named outputs (safetensors both ways):
/// inputs `obs` (B, 3*(context+1), H, W), `goal` (B, 3, H, W), `goal_mask` (B; 1 hides the
/// goal), `sample` (B, 8, 2), `timestep` (B); outputs `condition`, `noise`, `distance`. For
/// checking a converted checkpoint against one's own PyTorch run.
pub fn run(model: &Path, inputs: &Path, out: &Path) -> Result<()> {
    let device = candle_core::Device::Cpu;
    let (_, policy) = load_policy(model, &device)?;
    let tensors =
        candle_core::safetensors::load(inputs, &device).with_context(|| format!("reading {}", inputs.display()))?;
    let get = |name: &str| {
        tensors.get(name).cloned().with_context(|| format!("{}: no input tensor '{name}'", inputs.display()))
    };
    let masks: Vec<bool> =
        get("goal_mask")?.to_dtype(candle_core::DType::F32)?.to_vec1::<f32>()?.iter().map(|&m| m > 0.5).collect();
    let condition = policy.encode(&get("obs")?, &get("goal")?, &masks)?;
    let noise = policy.noise_pred_net.forward(&get("sample")?, &get("timestep")?, &condition)?;
    let distance = policy.dist_pred_net.forward(&condition)?;
    let outputs: std::collections::HashMap<String, candle_core::Tensor> =
        [("condition", condition), ("noise", noise), ("distance", distance)]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect();
    candle_core::safetensors::save(&outputs, out).with_context(|| format!("writing {}", out.display()))
}
