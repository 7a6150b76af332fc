"""navid's default monocular depth model: a small encoder-decoder CNN trained on simulator RGB →
ground-truth depth (`/sim/depth`), exported to ONNX for depth_node.

    python -m navid_training.depth --data /data/navid_sim --out runs/depth --steps 6000
    python -m navid_training.depth --data /data/navid_eval --out runs/depth --evaluate-only

Frames come from navid's episode logs (every `--every`-th camera frame with its depth), cached
per log; validation logs are held out by name hash; training is seeded and resumable like the
policy's. The exported model takes (1, 3, H, W) RGB scaled to [0, 1] and normalised with
ImageNet mean/std, and returns (1, 1, H, W) metric depth in metres (model kind `metric_depth`).
"""
from __future__ import annotations

import argparse
import io
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from PIL import Image
from torch import nn

from .data import DataError, cache_key, is_validation, list_logs, save_npz_atomically, stamp_seconds
from .model_card import dataset_command, repo_relative
from .samples import IMAGENET_MEAN, IMAGENET_STD

MAX_DEPTH_M = 12.0  # targets beyond (and sky) are clamped here


def read_depth_pairs(path: Path, every: int):
    """(rgb (N, H, W, 3) uint8, depth (N, H, W) float16 metres, +inf → MAX_DEPTH_M) for every
    `every`-th camera frame that has a depth image with the same stamp."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    images, depths = {}, {}
    try:
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            topics = ["/camera/image_raw/compressed", "/sim/depth"]
            for _s, channel, _m, msg in reader.iter_decoded_messages(topics=topics, log_time_order=True):
                t = round(stamp_seconds(msg.header), 6)
                if channel.topic == "/sim/depth":
                    if msg.encoding != "32FC1":
                        raise DataError(f"{path}: /sim/depth encoding {msg.encoding!r}, expected 32FC1")
                    depths[t] = np.frombuffer(bytes(msg.data), dtype="<f4").reshape(msg.height, msg.width)
                else:
                    images[t] = bytes(msg.data)
    except (McapError, OSError, ValueError, KeyError) as e:
        raise DataError(f"{path}: {e}") from e
    stamps = sorted(set(images) & set(depths))[::every]
    if not stamps:
        raise DataError(f"{path}: no camera frame with a /sim/depth of the same stamp")
    rgb = np.stack([np.asarray(Image.open(io.BytesIO(images[t])).convert("RGB")) for t in stamps])
    depth = np.stack([np.nan_to_num(depths[t], nan=0.0, posinf=MAX_DEPTH_M).clip(0, MAX_DEPTH_M) for t in stamps])
    return rgb, depth.astype(np.float16)


def prepare(data_dirs, cache: Path, every: int):
    from tqdm import tqdm

    cache.mkdir(parents=True, exist_ok=True)
    out = []
    for log in tqdm(list_logs(data_dirs), desc="prepare depth logs", unit="log"):
        target = cache / f"{log.stem}-depth{every}-{cache_key(log, (0, 0), every, '/sim/depth')}.npz"
        if not target.exists():
            try:
                rgb, depth = read_depth_pairs(log, every)
            except DataError as e:
                print(f"skipped {log}: {e}", file=sys.stderr)
                continue
            save_npz_atomically(target, rgb=rgb, depth=depth)
        out.append(target)
    return out


def load(paths):
    rgb, depth = [], []
    for p in paths:
        with np.load(p) as z:
            rgb.append(z["rgb"])
            depth.append(z["depth"])
    return np.concatenate(rgb), np.concatenate(depth)


def block(cin, cout, stride):
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1), nn.GroupNorm(8, cout), nn.SiLU(),
                         nn.Conv2d(cout, cout, 3, 1, 1), nn.GroupNorm(8, cout), nn.SiLU())


class DepthNet(nn.Module):
    """A U-Net of four stride-2 stages; predicts log depth, returns metres."""

    def __init__(self, widths=(16, 32, 64, 128)):
        super().__init__()
        self.down = nn.ModuleList()
        c = 3
        for w in widths:
            self.down.append(block(c, w, 2))
            c = w
        self.up = nn.ModuleList()
        for w in reversed(widths[:-1]):
            self.up.append(block(c + w, w, 1))
            c = w
        self.head = nn.Conv2d(c, 1, 3, 1, 1)

    def forward(self, x):
        size = x.shape[-2:]
        skips = []
        for d in self.down:
            x = d(x)
            skips.append(x)
        for u, s in zip(self.up, reversed(skips[:-1])):
            x = F.interpolate(x, size=s.shape[-2:], mode="bilinear", align_corners=False)
            x = u(torch.cat([x, s], dim=1))
        x = F.interpolate(self.head(x), size=size, mode="bilinear", align_corners=False)
        return torch.exp(x.clamp(-3.0, 3.0))  # 0.05 .. 20 m


def to_input(rgb: np.ndarray) -> torch.Tensor:
    x = torch.from_numpy(rgb).float().div_(255.0)
    x = (x - torch.tensor(IMAGENET_MEAN)) / torch.tensor(IMAGENET_STD)
    return x.permute(0, 3, 1, 2).contiguous()


def loss_fn(pred, target):
    valid = target > 0.05
    return (torch.log(pred[valid]) - torch.log(target[valid])).abs().mean()


@torch.no_grad()
def metrics(net, rgb, depth, batch=32, max_eval_depth=10.0):
    """AbsRel and δ<1.25 over pixels with true depth in (0.05, max_eval_depth) m."""
    abs_rel, delta, n = 0.0, 0.0, 0
    for i in range(0, len(rgb), batch):
        pred = net(to_input(rgb[i:i + batch]))[:, 0]
        t = torch.from_numpy(depth[i:i + batch].astype(np.float32))
        m = (t > 0.05) & (t < max_eval_depth)
        p, t = pred[m], t[m]
        abs_rel += ((p - t).abs() / t).sum().item()
        delta += (torch.maximum(p / t, t / p) < 1.25).sum().item()
        n += m.sum().item()
    return {"abs_rel": abs_rel / max(n, 1), "delta_1_25": delta / max(n, 1), "pixels": n}


def export_onnx(net, out: Path, height: int, width: int, info: dict):
    net.eval()
    tmp = out / "model.onnx.partial"
    torch.onnx.export(net, (torch.zeros(1, 3, height, width),), str(tmp), input_names=["image"],
                      output_names=["depth"], dynamo=False, opset_version=17)
    tmp.rename(out / "model.onnx")
    import yaml

    doc = {
        "name": info.get("name", "navid_depth"),
        "input": {"name": "image", "width": width, "height": height, "resize": "bilinear",
                  "channel_order": "rgb", "mean": list(IMAGENET_MEAN), "std": list(IMAGENET_STD)},
        "output": {"name": "depth", "kind": "metric_depth", "max_depth_m": MAX_DEPTH_M},
        "training": info,
    }
    (out / "depth_model.yaml").write_text(yaml.safe_dump(doc, sort_keys=False, default_flow_style=None))


def write_card(out: Path, eval_result: dict, eval_command: str, dataset_json: Path | None, eval_dataset_json: Path | None):
    """MODEL_CARD.md of a depth model directory from its depth_model.yaml, log and an evaluation."""
    import yaml

    doc = yaml.safe_load((out / "depth_model.yaml").read_text())
    tr = doc["training"]
    log = json.loads((out / "depth_log.json").read_text())
    size = (out / "model.onnx").stat().st_size / 1e6
    lines = [f"# Model card: {doc['name']}", "",
             "navid's bundled monocular depth model: a small U-Net (four stride-2 stages, widths 16/32/64/128, "
             "GroupNorm, SiLU) predicting log depth, trained by navid's PyTorch package on the simulator's RGB and "
             "ground-truth depth (training worlds only, with the simulator's domain randomisation).", "",
             f"- Input `{doc['input']['name']}`: (1, 3, {doc['input']['height']}, {doc['input']['width']}) RGB in [0, 1], "
             "ImageNet mean/std; output `depth`: (1, 1, H, W) metres (`metric_depth`), 0.05-20 m.",
             f"- model.onnx: {size:.1f} MB, opset 17 (torch.onnx, TorchScript exporter).", ""]
    lines += ["## Training", ""]
    if dataset_json and dataset_json.exists():
        ds = json.loads(dataset_json.read_text())
        lines.append(f"- Data: `{dataset_command(ds)}` ({ds['episodes']} episodes, "
                     f"{len(ds['worlds'])} training worlds); every 8th frame with its /sim/depth: "
                     f"{tr['frames']['train']} training and {tr['frames']['validation']} validation frames (logs held out by name hash).")
    lines += [f"- Command: `{tr['command']}`",
              f"- {tr['steps']} steps at batch {tr['batch']}, seed {tr['seed']}, {tr['train_time_s'] / 60:.0f} min on a "
              "2-core CPU machine; loss: L1 of log depth on pixels with true depth above 0.05 m (sky clamped to 12 m); "
              "random horizontal flips.", "",
              "| step | train log-L1 | validation AbsRel | validation δ<1.25 |", "|---|---|---|---|"]
    for r in log:
        lines.append(f"| {r['step']} | {r['train_log_l1']:.4f} | {r['abs_rel']:.4f} | {r['delta_1_25']:.4f} |")
    lines += ["", "## Evaluation worlds", ""]
    if eval_dataset_json and eval_dataset_json.exists():
        eds = json.loads(eval_dataset_json.read_text())
        lines.append(f"Logs: `{dataset_command(eds)}` ({', '.join(eds['worlds'])}, never seen in training).")
    lines += [f"Command: `{eval_command}`", "",
              "| frames | pixels (true depth 0.05-10 m) | AbsRel | δ<1.25 |", "|---|---|---|---|",
              f"| {eval_result['frames']} | {eval_result['pixels']:,} | {eval_result['abs_rel']:.4f} | {eval_result['delta_1_25']:.4f} |",
              "", "## Limits", "",
              "- Simulated images only; expect a domain gap on real cameras. For real robots use a Depth Anything V2 "
              "ONNX model (relative, with the ground-plane scale fit) or train on your own logs with depth.", ""]
    (out / "MODEL_CARD.md").write_text(repo_relative("\n".join(lines)))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, nargs="+", required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--cache", type=Path)
    p.add_argument("--every", type=int, default=8, help="use every n-th frame of each log")
    p.add_argument("--steps", type=int, default=6000)
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--val-fraction", type=float, default=0.05)
    p.add_argument("--val-every", type=int, default=500)
    p.add_argument("--checkpoint-every", type=int, default=500)
    p.add_argument("--threads", type=int, default=0)
    p.add_argument("--evaluate-only", action="store_true", help="score <out>/checkpoint.pt on --data and exit")
    p.add_argument("--card", type=Path, help="with --evaluate-only: write this model directory's MODEL_CARD.md")
    p.add_argument("--dataset-json", type=Path, help="dataset.json of the training data (for the card)")
    args = p.parse_args(argv)
    torch.set_flush_denormal(True)
    if args.threads:
        torch.set_num_threads(args.threads)
    args.out.mkdir(parents=True, exist_ok=True)
    paths = prepare(args.data, args.cache or args.out / "cache", args.every)
    ckpt_path = args.out / "checkpoint.pt"
    net = DepthNet()
    if args.evaluate_only:
        net.load_state_dict(torch.load(ckpt_path, weights_only=False)["model"])
        rgb, depth = load(paths)
        result = {"logs": len(paths), "frames": len(rgb), **metrics(net.eval(), rgb, depth)}
        print(json.dumps(result))
        if args.card:
            data_json = next((d / "dataset.json" for d in args.data if (d / "dataset.json").exists()), None)
            write_card(args.card, result, "python -m navid_training.depth " + " ".join(sys.argv[1:] if argv is None else argv),
                       args.dataset_json, data_json)
        return
    name = lambda q: q.name.rsplit("-", 2)[0]  # noqa: E731
    train_paths = [q for q in paths if not is_validation(name(q), args.val_fraction)]
    val_paths = [q for q in paths if is_validation(name(q), args.val_fraction)]
    rgb, depth = load(train_paths)
    val_rgb, val_depth = load(val_paths)
    print(f"{len(rgb)} training frames from {len(train_paths)} logs, {len(val_rgb)} validation frames", file=sys.stderr)
    torch.manual_seed(args.seed)
    opt = torch.optim.AdamW(net.parameters(), lr=args.lr, weight_decay=1e-4)
    warm = 200
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: (s + 1) / warm if s < warm else 0.5 * (1 + math.cos(math.pi * min(1.0, (s - warm) / max(1, args.steps - warm)))))
    rng = np.random.default_rng(args.seed)
    step, log, train_time = 0, [], 0.0
    if ckpt_path.exists():
        ck = torch.load(ckpt_path, weights_only=False)
        net.load_state_dict(ck["model"])
        opt.load_state_dict(ck["opt"])
        sched.load_state_dict(ck["sched"])
        rng.bit_generator.state = ck["rng"]
        step, log, train_time = ck["step"], ck["log"], ck["train_time_s"]
        print(f"resumed at step {step}", file=sys.stderr)
    from tqdm import tqdm

    bar = tqdm(total=args.steps, initial=step, desc="train depth", unit="step", mininterval=1 if sys.stderr.isatty() else 30)
    losses = []
    while step < args.steps:
        t0 = time.perf_counter()
        idx = rng.integers(0, len(rgb), args.batch)
        x, t = rgb[idx], depth[idx].astype(np.float32)
        flip = rng.random(args.batch) < 0.5  # mirror images: the world has no handedness
        x[flip], t[flip] = x[flip][:, :, ::-1], t[flip][:, :, ::-1]
        net.train()
        loss = loss_fn(net(to_input(np.ascontiguousarray(x)))[:, 0], torch.from_numpy(np.ascontiguousarray(t)))
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        step += 1
        train_time += time.perf_counter() - t0
        losses.append(loss.item())
        bar.update(1)
        if step % args.val_every == 0 or step == args.steps:
            m = metrics(net.eval(), val_rgb, val_depth)
            log.append({"step": step, "train_log_l1": float(np.mean(losses)), **m, "train_time_s": round(train_time, 1)})
            losses = []
            bar.write(json.dumps(log[-1]))
        if step % args.checkpoint_every == 0 or step == args.steps:
            torch.save({"model": net.state_dict(), "opt": opt.state_dict(), "sched": sched.state_dict(),
                        "rng": rng.bit_generator.state, "step": step, "log": log, "train_time_s": train_time},
                       ckpt_path.with_suffix(".partial"))
            ckpt_path.with_suffix(".partial").rename(ckpt_path)
            h, w = rgb.shape[1:3]
            export_onnx(net, args.out, h, w, {
                "command": "python -m navid_training.depth " + " ".join(sys.argv[1:] if argv is None else argv),
                "data": [str(d) for d in args.data], "frames": {"train": len(rgb), "validation": len(val_rgb)},
                "steps": step, "batch": args.batch, "seed": args.seed, "train_time_s": round(train_time, 1),
                "validation": log[-1] if log else None})
            (args.out / "depth_log.json").write_text(json.dumps(log, indent=1))
    bar.close()
    print(f"depth model written to {args.out} (step {step})", file=sys.stderr)


if __name__ == "__main__":
    main()
