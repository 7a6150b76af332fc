"""PyTorch side of `navid bench model`: one planning cycle's network work — encode once (4
observations + goal), 10 UNet steps at batch N, the distance head — medians over repeats, as one
JSON line in the same fields.

    python -m navid_training.bench models/navid_default [--samples 8] [--threads 2]
    python -m navid_training.bench models/nomad --random-weights   # writes seeded weights first
"""
import argparse
import json
import sys
import time
from pathlib import Path

import torch

from .export import arch_from_yaml, load_model_dir


def wave(shape, rate):
    n = 1
    for s in shape:
        n *= s
    return torch.sin(torch.arange(n, dtype=torch.float32) * rate).reshape(shape)


def table(lines) -> str:
    """Markdown of JSON lines from `navid bench model` and this module."""
    out = ["| model | parameters | implementation | flush-to-zero | threads | encode (ms) | 10 UNet steps x N (ms) "
           "| distance (ms) | cycle (ms) |", "|---|---|---|---|---|---|---|---|---|"]
    for line in lines:
        if not line.strip():
            continue
        r = json.loads(line)
        ftz = "on" if r["flush_to_zero"] else "off"
        out.append(f"| {r['model']} | {r['parameters']:,} | {r['implementation']} | {ftz} | {r['threads']} | "
                   f"{r['encode_ms']:.1f} | {r['unet_steps_ms']:.1f} | {r['distance_ms']:.2f} | {r['cycle_ms']:.1f} |")
    return "\n".join(out)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    if argv is None and len(sys.argv) > 1 and sys.argv[1] == "--table":
        print(table(sys.stdin))
        return
    p.add_argument("model", type=Path)
    p.add_argument("--samples", type=int, default=8)
    p.add_argument("--repeats", type=int, default=20)
    p.add_argument("--threads", type=int, default=0)
    p.add_argument("--no-ftz", action="store_true")
    p.add_argument("--random-weights", action="store_true", help="write seeded random weights if none exist")
    args = p.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    if not args.no_ftz:
        torch.set_flush_denormal(True)
    if args.random_weights and not (args.model / "model.safetensors").exists():
        import yaml
        from safetensors.torch import save_file

        from .model import Policy

        torch.manual_seed(0)
        net = Policy(**arch_from_yaml(yaml.safe_load((args.model / "model.yaml").read_text())))
        save_file({k: v.contiguous() for k, v in net.state_dict().items()}, str(args.model / "model.safetensors"))
    doc, net = load_model_dir(args.model)
    w, h = doc["image_size"]
    ctx = doc["context_size"]
    obs, goal = wave((1, 3 * (ctx + 1), h, w), 0.0137), wave((1, 3, h, w), 0.0091)
    noise = wave((args.samples, doc["trajectory_length"], 2), 0.77)
    enc, unet, dist, total = [], [], [], []
    with torch.inference_mode():
        for r in range(args.repeats + 2):
            t0 = time.perf_counter()
            cond = net.vision_encoder(obs, goal, torch.zeros(1, dtype=torch.long))
            t1 = time.perf_counter()
            c = cond.expand(args.samples, -1)
            x = noise.clone()
            for t in range(9, -1, -1):
                eps = net.noise_pred_net(x, torch.full((args.samples,), t), c)
                x = x * 0.9 + eps * 0.1
            x.numpy()
            t2 = time.perf_counter()
            net.dist_pred_net(cond).numpy()
            t3 = time.perf_counter()
            if r >= 2:
                enc.append((t1 - t0) * 1e3)
                unet.append((t2 - t1) * 1e3)
                dist.append((t3 - t2) * 1e3)
                total.append((t3 - t0) * 1e3)

    def median(v):
        return sorted(v)[len(v) // 2]

    print(json.dumps({
        "implementation": f"pytorch {torch.__version__}", "model": doc["name"],
        "parameters": sum(p.numel() for p in net.parameters()), "samples": args.samples,
        "threads": torch.get_num_threads(), "flush_to_zero": not args.no_ftz, "encode_ms": median(enc),
        "unet_steps_ms": median(unet), "distance_ms": median(dist), "cycle_ms": median(total),
    }))


if __name__ == "__main__":
    main()
