"""A model directory as navid's Rust nodes load it: `model.safetensors` + `model.yaml`
(crates/navid_model/src/config.rs is the schema)."""
from __future__ import annotations

from pathlib import Path

import yaml
from safetensors.torch import save_file

from .samples import IMAGENET_MEAN, IMAGENET_STD


def model_yaml(name, arch, sampling, size, training=None, rate_hz=4.0) -> dict:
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
        "waypoint_labels": sampling.waypoints,
        "normalisation": {"mean": list(IMAGENET_MEAN), "std": list(IMAGENET_STD)},
        "frame_rate_hz": float(rate_hz),
    }
    if arch.get("point_goal_hidden"):
        from .model import POINT_GOAL_RANGE_M

        doc["point_goal"] = {"hidden": arch["point_goal_hidden"], "range_m": POINT_GOAL_RANGE_M}
    if training is not None:
        doc["training"] = training
    return doc


def export_model(out: Path, name, state_dict, arch, sampling, size, training=None, rate_hz=4.0):
    tensors = {k: v.detach().float().cpu().contiguous() for k, v in state_dict.items() if v.dtype.is_floating_point}
    tmp = out / "model.safetensors.partial"
    save_file(tensors, str(tmp))
    tmp.rename(out / "model.safetensors")
    (out / "model.yaml").write_text(yaml.safe_dump(model_yaml(name, arch, sampling, size, training, rate_hz), sort_keys=False, default_flow_style=None))


def arch_from_yaml(doc: dict) -> dict:
    """Policy(**arch) keyword arguments for a model.yaml document (the inverse of model_yaml)."""
    enc = doc["encoder"]
    arch = dict(d_model=doc["d_model"], heads=doc["heads"], layers=doc["layers"],
                ff_factor=doc["ff_dim"] // doc["d_model"], step_embed=doc["unet"]["step_embed_dim"],
                down_dims=tuple(doc["unet"]["down_dims"]), kernel_size=doc["unet"]["kernel_size"],
                groups=doc["groups"], context_size=doc["context_size"])
    if doc.get("point_goal"):
        arch.update(point_goal_hidden=doc["point_goal"]["hidden"])
    if enc["kind"] == "small_cnn":
        arch.update(widths=tuple(enc["widths"]), encoder="small_cnn")
    else:
        arch.update(encoder=enc["kind"])
    return arch


def load_model_dir(path: Path):
    """(model.yaml document, Policy with the directory's weights, in eval mode)."""
    from safetensors.torch import load_file

    from .model import Policy

    doc = yaml.safe_load((path / "model.yaml").read_text())
    net = Policy(**arch_from_yaml(doc))
    state = {k.removeprefix("module."): v for k, v in load_file(str(path / "model.safetensors")).items()}
    missing, _unexpected = net.load_state_dict(state, strict=False)
    missing = [m for m in missing if not m.endswith("pos_enc")]
    if missing:
        raise SystemExit(f"{path}: weights lack {missing[:5]}")
    return doc, net.eval()
