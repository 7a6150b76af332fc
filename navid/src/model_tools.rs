//! `navid model ...`: look into model directories (`model.yaml` + `model.safetensors`).

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result};
use navid_model::config::model_files;
use navid_model::{load_policy, load_tensors, parameter_count, ModelConfig};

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
    for (module, count) in &per_module {
        out.push_str(&format!("  {module:<16} {count} parameters\n"));
    }
    load_policy(path, &device).with_context(|| format!("building the network from {}", weights.display()))?;
    out.push_str("network:    builds from these weights\n");
    Ok(out)
}
