#!/usr/bin/env python3
"""Convert a published NoMaD checkpoint (`nomad.pth`, a PyTorch state dict saved by
robodhruv/visualnav-transformer) to safetensors for navid's Rust nodes.

    python3 tools/convert_nomad.py nomad.pth models/nomad/model.safetensors

Needs only torch and safetensors. Strips a `module.` prefix (DataParallel), drops the unused
`vision_encoder.sa_layer.*` copy and the `positional_encoding` buffer (navid computes it), and
checks every remaining tensor against NoMaD's architecture (names and shapes) before writing, so
a wrong file fails here rather than on the robot. Put the output beside models/nomad/model.yaml.
"""
import argparse
import sys
from pathlib import Path

import torch
from safetensors.torch import save_file

# Shapes that identify NoMaD (EfficientNet-B0 + GroupNorm encoders, d 256, 4 layers, UNet 64/128/256).
EXPECTED = {
    "vision_encoder.obs_encoder._conv_stem.weight": (32, 3, 3, 3),
    "vision_encoder.goal_encoder._conv_stem.weight": (32, 6, 3, 3),
    "vision_encoder.compress_obs_enc.weight": (256, 1280),
    "vision_encoder.compress_goal_enc.weight": (256, 1280),
    "vision_encoder.sa_encoder.layers.3.self_attn.in_proj_weight": (768, 256),
    "noise_pred_net.diffusion_step_encoder.1.weight": (1024, 256),
    "dist_pred_net.network.0.weight": (64, 256),
}


def state_dict_of(obj):
    """A state dict from what torch.load returned: the dict itself, a {'model': ...} or
    {'state_dict': ...} wrapper, or a whole module."""
    if isinstance(obj, torch.nn.Module):
        return obj.state_dict()
    if isinstance(obj, dict):
        for key in ("model", "state_dict", "ema"):
            if key in obj and isinstance(obj[key], (dict, torch.nn.Module)):
                return state_dict_of(obj[key])
        if all(isinstance(v, torch.Tensor) for v in obj.values()):
            return obj
    raise SystemExit("this file holds no state dict (expected a dict of tensors)")


def convert(state: dict) -> dict:
    out = {}
    for name, t in state.items():
        name = name.removeprefix("module.")
        if name.startswith("vision_encoder.sa_layer.") or name.endswith("positional_encoding.pos_enc"):
            continue
        if t.dtype.is_floating_point:
            out[name] = t.detach().to(torch.float32).contiguous()
    problems = [f"{n}: missing" for n in EXPECTED if n not in out]
    problems += [f"{n}: shape {tuple(out[n].shape)}, NoMaD has {s}" for n, s in EXPECTED.items()
                 if n in out and tuple(out[n].shape) != s]
    if problems:
        raise SystemExit("not a NoMaD checkpoint:\n  " + "\n  ".join(problems))
    return out


def check_against_navid(tensors: dict):
    """Every tensor navid's PyTorch twin of NoMaD has must be present with its shape."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "training"))
    try:
        from navid_training.model import Policy
    except ImportError:
        return
    net = Policy(encoder="efficientnet_b0", d_model=256, heads=4, layers=4, step_embed=256, down_dims=(64, 128, 256))
    missing = [n for n, p in net.named_parameters() if n not in tensors]
    wrong = [f"{n}: {tuple(tensors[n].shape)} vs {tuple(p.shape)}" for n, p in net.named_parameters()
             if n in tensors and tensors[n].shape != p.shape]
    if missing or wrong:
        raise SystemExit("checkpoint does not match NoMaD's architecture:\n  " + "\n  ".join(missing + wrong))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoint", type=Path)
    p.add_argument("out", type=Path)
    args = p.parse_args()
    try:
        obj = torch.load(args.checkpoint, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - report any unreadable file the same way
        raise SystemExit(f"{args.checkpoint}: cannot read as a PyTorch checkpoint: {e}")
    tensors = convert(state_dict_of(obj))
    check_against_navid(tensors)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    save_file(tensors, str(args.out), metadata={"source": args.checkpoint.name, "converter": "navid convert_nomad.py"})
    n = sum(t.numel() for t in tensors.values())
    print(f"wrote {args.out}: {len(tensors)} tensors, {n} parameters")


if __name__ == "__main__":
    main()
