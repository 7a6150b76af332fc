"""A model directory as navid's Rust nodes load it: `model.safetensors` + `model.yaml`
(crates/navid_model/src/config.rs is the schema)."""
from __future__ import annotations

from pathlib import Path

import yaml
from safetensors.torch import save_file

from .samples import IMAGENET_MEAN, IMAGENET_STD


def model_yaml(name, arch, sampling, size, training=None) -> dict:
    doc = {
        "name": name,
        "image_size": [int(size[0]), int(size[1])],
        "context_size": sampling.context_size,
        "trajectory_length": sampling.horizon,
        "encoder": {"kind": "small_cnn", "widths": list(arch["widths"])},
        "d_model": arch["d_model"],
        "heads": arch["heads"],
        "layers": arch["layers"],
        "ff_dim": arch["ff_factor"] * arch["d_model"],
        "groups": arch["groups"],
        "unet": {"step_embed_dim": arch["step_embed"], "down_dims": list(arch["down_dims"]),
                 "kernel_size": arch["kernel_size"]},
        "action_stats": {"min": list(sampling.action_min), "max": list(sampling.action_max)},
        "metric_waypoint_spacing_m": sampling.metric_spacing_m,
        "normalisation": {"mean": list(IMAGENET_MEAN), "std": list(IMAGENET_STD)},
    }
    if training is not None:
        doc["training"] = training
    return doc


def export_model(out: Path, name, state_dict, arch, sampling, size, training=None):
    tensors = {k: v.detach().float().contiguous() for k, v in state_dict.items() if v.dtype.is_floating_point}
    tmp = out / "model.safetensors.partial"
    save_file(tensors, str(tmp))
    tmp.rename(out / "model.safetensors")
    (out / "model.yaml").write_text(yaml.safe_dump(model_yaml(name, arch, sampling, size, training), sort_keys=False, default_flow_style=None))
