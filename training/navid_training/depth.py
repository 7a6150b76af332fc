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
import re
import shlex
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
    """A U-Net of four stride-2 stages; predicts log depth, returns metres. With `uncertainty`,
    a small second head predicts the expected absolute error of the log depth (about the
    relative depth error), returned as a second output. It reads the decoder's features
    detached, so learning the error never changes the depth."""

    def __init__(self, widths=(16, 32, 64, 128), uncertainty=False):
        super().__init__()
        self.uncertainty = uncertainty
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
        if uncertainty:
            self.error_head = nn.Sequential(nn.Conv2d(c + 1, c, 3, 1, 1), nn.SiLU(), nn.Conv2d(c, 1, 3, 1, 1))
            with torch.no_grad():  # start at a flat 5 %
                self.error_head[2].weight.zero_()
                self.error_head[2].bias.fill_(math.log(0.05))

    def forward_log(self, x):
        """(log depth, log expected |log error| or None), each (N, 1, H, W)."""
        size = x.shape[-2:]
        skips = []
        for d in self.down:
            x = d(x)
            skips.append(x)
        for u, s in zip(self.up, reversed(skips[:-1])):
            x = F.interpolate(x, size=s.shape[-2:], mode="bilinear", align_corners=False)
            x = u(torch.cat([x, s], dim=1))
        head = self.head(x)
        log_depth = F.interpolate(head, size=size, mode="bilinear", align_corners=False).clamp(-3.0, 3.0)  # 0.05 .. 20 m
        if not self.uncertainty:
            return log_depth, None
        error = self.error_head(torch.cat([x, head], dim=1).detach())
        return log_depth, F.interpolate(error, size=size, mode="bilinear", align_corners=False).clamp(-7.0, 1.0)

    def forward(self, x):
        log_depth, log_error = self.forward_log(x)
        if log_error is None:
            return torch.exp(log_depth)
        return torch.exp(log_depth), torch.exp(log_error)


def init_from_onnx(net: DepthNet, path: Path):
    """Copy the weights of an exported DepthNet ONNX file (same widths) into `net`: named
    initialisers by name, GroupNorm's scale and shift (which the exporter leaves unnamed) in graph
    order. A network with an error head keeps its own (new) error head when the file has none."""
    import onnx
    from onnx import numpy_helper

    inits = onnx.load(str(path)).graph.initializer
    named = {i.name: numpy_helper.to_array(i) for i in inits if not i.name.startswith("onnx::")}
    unnamed = [numpy_helper.to_array(i) for i in inits if i.name.startswith("onnx::")]
    state = net.state_dict()
    norms = [k[: -len(".weight")] for k in state if k.endswith(".weight") and state[k].ndim == 1]
    if len(unnamed) != 2 * len(norms):
        raise ValueError(f"{path}: {len(unnamed)} unnamed initialisers, expected {2 * len(norms)} (GroupNorm scale, shift)")
    for k, (scale, shift) in zip(norms, zip(unnamed[0::2], unnamed[1::2])):
        named[k + ".weight"], named[k + ".bias"] = scale.reshape(-1), shift.reshape(-1)
    with torch.no_grad():
        for k, v in state.items():
            if k not in named:
                if k.startswith("error_head.") and not any(n.startswith("error_head.") for n in named):
                    continue
                raise ValueError(f"{path}: no weights for {k}")
            src = torch.from_numpy(named[k].copy())
            if src.shape != v.shape:
                raise ValueError(f"{path}: {k} has shape {tuple(src.shape)}, the network {tuple(v.shape)}")
            v.copy_(src)


def to_input(rgb: np.ndarray) -> torch.Tensor:
    x = torch.from_numpy(rgb).float().div_(255.0)
    x = (x - torch.tensor(IMAGENET_MEAN)) / torch.tensor(IMAGENET_STD)
    return x.permute(0, 3, 1, 2).contiguous()


def gradient_loss(residual, valid, scales=(1, 2, 4)):
    """MiDaS's gradient matching on the log-depth residual: mean |d/dx| + |d/dy| over pairs of
    valid neighbours, at full, half and quarter resolution. It asks for sharp depth steps where
    the truth has them (wall ends, doorways), which a plain per-pixel loss blurs."""
    total = residual.new_zeros(())
    for s in scales:
        r, m = residual[:, ::s, ::s], valid[:, ::s, ::s]
        mx, my = m[:, :, 1:] & m[:, :, :-1], m[:, 1:, :] & m[:, :-1, :]
        gx, gy = (r[:, :, 1:] - r[:, :, :-1]).abs(), (r[:, 1:, :] - r[:, :-1, :]).abs()
        n = mx.sum() + my.sum()
        total = total + (gx[mx].sum() + gy[my].sum()) / n.clamp(min=1)
    return total / len(scales)


def loss_fn(log_pred, target, log_error=None, grad_weight=0.0, error_weight=0.5, parts=None):
    """L1 of log depth on pixels with true depth above 0.05 m, plus `grad_weight` × the gradient
    loss, plus (with an error head) `error_weight` × a Laplace negative log-likelihood of the
    absolute log residual under the predicted scale. The residual is detached there, so the
    error head learns how wrong the depth is without pulling the depth towards easy pixels."""
    valid = target > 0.05
    residual = log_pred - torch.log(target.clamp(min=0.05))
    loss = residual[valid].abs().mean()
    if parts is not None:
        parts["log_l1"] = loss.item()
    if grad_weight:
        loss = loss + grad_weight * gradient_loss(residual, valid)
    if log_error is not None:
        r, b = residual.detach()[valid].abs(), log_error[valid]
        loss = loss + error_weight * (r * torch.exp(-b) + b).mean()
    return loss


ERROR_THRESHOLD = 0.03  # the predicted error at which the card scores the pixels kept


@torch.no_grad()
def metrics(net, rgb, depth, batch=32, max_eval_depth=10.0):
    """AbsRel and δ<1.25 over pixels with true depth in (0.05, max_eval_depth) m; for a network
    with an error head also the share of those pixels whose predicted error is at most
    ERROR_THRESHOLD and their AbsRel (what depth_node keeps with `max_predicted_error` there)."""
    abs_rel, delta, n, kept, kept_abs_rel = 0.0, 0.0, 0, 0, 0.0
    with_error = False
    for i in range(0, len(rgb), batch):
        out = net(to_input(rgb[i:i + batch]))
        pred, error = (out[0][:, 0], out[1][:, 0]) if isinstance(out, tuple) else (out[:, 0], None)
        t = torch.from_numpy(depth[i:i + batch].astype(np.float32))
        m = (t > 0.05) & (t < max_eval_depth)
        rel = (pred[m] - t[m]).abs() / t[m]
        abs_rel += rel.sum().item()
        delta += (torch.maximum(pred[m] / t[m], t[m] / pred[m]) < 1.25).sum().item()
        n += m.sum().item()
        if error is not None:
            with_error = True
            keep = error[m] <= ERROR_THRESHOLD
            kept += keep.sum().item()
            kept_abs_rel += rel[keep].sum().item()
    out = {"abs_rel": abs_rel / max(n, 1), "delta_1_25": delta / max(n, 1), "pixels": n}
    if with_error:
        out.update({"kept_share": kept / max(n, 1), "kept_abs_rel": kept_abs_rel / max(kept, 1)})
    return out


def export_onnx(net, out: Path, height: int, width: int, info: dict):
    net.eval()
    tmp = out / "model.onnx.partial"
    outputs = ["depth", "uncertainty"] if net.uncertainty else ["depth"]
    torch.onnx.export(net, (torch.zeros(1, 3, height, width),), str(tmp), input_names=["image"],
                      output_names=outputs, dynamo=False, opset_version=17)
    tmp.rename(out / "model.onnx")
    import yaml

    doc = {
        "name": info.get("name", "navid_depth"),
        "input": {"name": "image", "width": width, "height": height, "resize": "bilinear",
                  "channel_order": "rgb", "mean": list(IMAGENET_MEAN), "std": list(IMAGENET_STD)},
        "output": {"name": "depth", "kind": "metric_depth", "max_depth_m": MAX_DEPTH_M},
        "training": info,
    }
    if net.uncertainty:
        doc["output"]["uncertainty"] = {"name": "uncertainty", "kind": "log_abs_error"}
    (out / "depth_model.yaml").write_text(yaml.safe_dump(doc, sort_keys=False, default_flow_style=None))


def write_card(out: Path, eval_result: dict, eval_command: str, dataset_json: list[Path] | None, eval_dataset_json: Path | None):
    """MODEL_CARD.md of a depth model directory from its depth_model.yaml, log and an evaluation."""
    import yaml

    doc = yaml.safe_load((out / "depth_model.yaml").read_text())
    tr = doc["training"]
    log = json.loads((out / "depth_log.json").read_text())
    size = (out / "model.onnx").stat().st_size / 1e6
    lines = [f"# Model card: {doc['name']}", "",
             "navid's bundled monocular depth model: a small U-Net (four stride-2 stages, widths 16/32/64/128, "
             "GroupNorm, SiLU) predicting log depth, trained by navid's PyTorch package on the simulator's RGB and "
             "ground-truth depth (training worlds only, with the simulator's domain randomisation)."
             + (" A second small head, on the decoder's features detached, predicts each pixel's depth error."
                if tr.get("uncertainty") else ""), "",
             f"- Input `{doc['input']['name']}`: (1, 3, {doc['input']['height']}, {doc['input']['width']}) RGB in [0, 1], "
             "ImageNet mean/std; output `depth`: (1, 1, H, W) metres (`metric_depth`), 0.05-20 m.",
             f"- model.onnx: {size:.1f} MB, opset 17 (torch.onnx, TorchScript exporter).", ""]
    lines += ["## Training", ""]
    sets = [json.loads(d.read_text()) for d in dataset_json or [] if d.exists()]
    if sets:
        described = "; ".join(f"`{dataset_command(ds)}` ({ds['episodes']} episodes, {len(ds['worlds'])} training worlds)"
                              for ds in sets)
        lines.append(f"- Data: {described}; every {ordinal(tr.get('every', 8))} frame with its /sim/depth: "
                     f"{tr['frames']['train']} training and {tr['frames']['validation']} validation frames (logs held out by name hash).")
    loss = "L1 of log depth on pixels with true depth above 0.05 m (sky clamped to 12 m)"
    if tr.get("grad_weight"):
        loss += f" + {tr['grad_weight']} × log-depth gradient matching at 1, 1/2 and 1/4 resolution"
    if tr.get("uncertainty"):
        loss += (f" + {tr['error_weight']} × Laplace negative log-likelihood of the (detached) absolute log error "
                 "under the error head's prediction")
    lines += [f"- Command: `{tr['command']}`",
              f"- {tr['steps']} steps at batch {tr['batch']}, seed {tr['seed']}, {tr['train_time_s'] / 60:.0f} min on a "
              f"2-core CPU machine; loss: {loss}; random horizontal flips."]
    if tr.get("init_onnx"):
        lines.append(f"- Started from the weights of `{tr['init_onnx']}` ({tr.get('init_note') or 'an earlier export of this network'}).")
    if tr.get("uncertainty"):
        lines.append(f"- Second output `uncertainty`: the predicted absolute log-depth error (about the relative error); "
                     f"depth_node's `max_predicted_error` masks pixels above it. The tables' kept columns score the pixels "
                     f"whose predicted error is at most {ERROR_THRESHOLD} (depth_node's default threshold is looser: see the README).")
    kept = any("kept_share" in r for r in log)
    head = "| step | train log-L1 | validation AbsRel | validation δ<1.25 |" + (" kept share | kept AbsRel |" if kept else "")
    lines += ["", head, "|---|---|---|---|" + ("---|---|" if kept else "")]
    for r in log:
        row = f"| {r['step']} | {r['train_log_l1']:.4f} | {r['abs_rel']:.4f} | {r['delta_1_25']:.4f} |"
        if kept:
            row += f" {r.get('kept_share', float('nan')):.3f} | {r.get('kept_abs_rel', float('nan')):.4f} |"
        lines.append(row)
    lines += ["", "## Evaluation worlds", ""]
    if eval_dataset_json and eval_dataset_json.exists():
        eds = json.loads(eval_dataset_json.read_text())
        lines.append(f"Logs: `{dataset_command(eds)}` ({', '.join(eds['worlds'])}, never seen in training).")
    lines += [f"Command: `{eval_command}`", "", *eval_table(eval_result),
              "", "## Limits", "",
              "- Simulated images only; expect a domain gap on real cameras. For real robots use a Depth Anything V2 "
              "ONNX model (relative, with the ground-plane scale fit) or train on your own logs with depth.", ""]
    (out / "MODEL_CARD.md").write_text(repo_relative("\n".join(lines)))


def eval_table(eval_result: dict) -> list[str]:
    kept = "kept_share" in eval_result
    return ["| frames | pixels (true depth 0.05-10 m) | AbsRel | δ<1.25 |" + (" kept share | kept AbsRel |" if kept else ""),
            "|---|---|---|---|" + ("---|---|" if kept else ""),
            f"| {eval_result['frames']} | {eval_result['pixels']:,} | {eval_result['abs_rel']:.4f} | {eval_result['delta_1_25']:.4f} |"
            + (f" {eval_result['kept_share']:.3f} | {eval_result['kept_abs_rel']:.4f} |" if kept else "")]


def append_card_section(card_dir: Path, title: str, eval_result: dict, eval_command: str, eval_dataset_json: Path | None):
    """Add (or replace) a `## title` section with one more evaluation before the card's Limits."""
    card = card_dir / "MODEL_CARD.md"
    text = card.read_text()
    section = [f"## {title}", ""]
    if eval_dataset_json and eval_dataset_json.exists():
        section.append(f"Logs: `{dataset_command(json.loads(eval_dataset_json.read_text()))}`.")
    section += [f"Command: `{eval_command}`", "", *eval_table(eval_result), "", ""]
    parts = re.split(r"(?m)^(?=## )", text)
    parts = [q for q in parts if not q.startswith(f"## {title}\n")]
    limits = next((i for i, q in enumerate(parts) if q.startswith("## Limits")), len(parts))
    parts.insert(limits, "\n".join(section))
    card.write_text(repo_relative("".join(parts)))


def ordinal(n: int) -> str:
    return f"{n}{'st' if n == 1 else 'nd' if n == 2 else 'rd' if n == 3 else 'th'}"


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, nargs="+", required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--cache", type=Path)
    p.add_argument("--every", type=int, default=8, help="use every n-th frame of each log")
    p.add_argument("--steps", type=int, default=6000)
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--warmup", type=int, default=200, help="steps of linear learning-rate warm-up")
    p.add_argument("--grad-weight", type=float, default=0.0, help="weight of the log-depth gradient loss")
    p.add_argument("--uncertainty", action="store_true", help="add a head predicting each pixel's depth error")
    p.add_argument("--error-weight", type=float, default=0.5, help="weight of the error head's loss")
    p.add_argument("--init-onnx", type=Path, help="start from the weights of an exported model (same widths)")
    p.add_argument("--init-note", default="", help="where the --init-onnx model came from, for the model card")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--val-fraction", type=float, default=0.05)
    p.add_argument("--val-every", type=int, default=500)
    p.add_argument("--checkpoint-every", type=int, default=500)
    p.add_argument("--threads", type=int, default=0)
    p.add_argument("--evaluate-only", action="store_true", help="score <out>/checkpoint.pt on --data and exit")
    p.add_argument("--card", type=Path, help="with --evaluate-only: write this model directory's MODEL_CARD.md")
    p.add_argument("--dataset-json", type=Path, nargs="+", help="dataset.json of each training set (for the card)")
    p.add_argument("--card-section", help="with --card: add this evaluation to the card as a section of this title "
                                          "instead of writing the card")
    args = p.parse_args(argv)
    command = "python -m navid_training.depth " + shlex.join(sys.argv[1:] if argv is None else argv)
    torch.set_flush_denormal(True)
    if args.threads:
        torch.set_num_threads(args.threads)
    args.out.mkdir(parents=True, exist_ok=True)
    paths = prepare(args.data, args.cache or args.out / "cache", args.every)
    ckpt_path = args.out / "checkpoint.pt"
    if args.evaluate_only:
        ck = torch.load(ckpt_path, weights_only=False)
        net = DepthNet(uncertainty=ck.get("uncertainty", False))
        net.load_state_dict(ck["model"])
        rgb, depth = load(paths)
        result = {"logs": len(paths), "frames": len(rgb), **metrics(net.eval(), rgb, depth)}
        print(json.dumps(result))
        if args.card:
            data_json = next((d / "dataset.json" for d in args.data if (d / "dataset.json").exists()), None)
            if args.card_section:
                append_card_section(args.card, args.card_section, result, command, data_json)
            else:
                write_card(args.card, result, command, args.dataset_json, data_json)
        return
    name = lambda q: q.name.rsplit("-", 2)[0]  # noqa: E731
    train_paths = [q for q in paths if not is_validation(name(q), args.val_fraction)]
    val_paths = [q for q in paths if is_validation(name(q), args.val_fraction)]
    rgb, depth = load(train_paths)
    val_rgb, val_depth = load(val_paths)
    print(f"{len(rgb)} training frames from {len(train_paths)} logs, {len(val_rgb)} validation frames", file=sys.stderr)
    torch.manual_seed(args.seed)
    net = DepthNet(uncertainty=args.uncertainty)
    if args.init_onnx:
        init_from_onnx(net, args.init_onnx)
    opt = torch.optim.AdamW(net.parameters(), lr=args.lr, weight_decay=1e-4)
    warm = max(1, args.warmup)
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
        log_depth, log_error = net.forward_log(to_input(np.ascontiguousarray(x)))
        parts = {}
        loss = loss_fn(log_depth[:, 0], torch.from_numpy(np.ascontiguousarray(t)),
                       None if log_error is None else log_error[:, 0], args.grad_weight, args.error_weight, parts)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        step += 1
        train_time += time.perf_counter() - t0
        losses.append(parts["log_l1"])
        bar.update(1)
        if step % args.val_every == 0 or step == args.steps:
            m = metrics(net.eval(), val_rgb, val_depth)
            log.append({"step": step, "train_log_l1": float(np.mean(losses)), **m, "train_time_s": round(train_time, 1)})
            losses = []
            bar.write(json.dumps(log[-1]))
        if step % args.checkpoint_every == 0 or step == args.steps:
            torch.save({"model": net.state_dict(), "opt": opt.state_dict(), "sched": sched.state_dict(),
                        "rng": rng.bit_generator.state, "step": step, "log": log, "train_time_s": train_time,
                        "uncertainty": args.uncertainty},
                       ckpt_path.with_suffix(".partial"))
            ckpt_path.with_suffix(".partial").rename(ckpt_path)
            h, w = rgb.shape[1:3]
            export_onnx(net, args.out, h, w, {
                "command": command,
                "data": [str(d) for d in args.data], "frames": {"train": len(rgb), "validation": len(val_rgb)},
                "steps": step, "every": args.every, "batch": args.batch, "seed": args.seed, "lr": args.lr, "train_time_s": round(train_time, 1),
                "grad_weight": args.grad_weight, "uncertainty": args.uncertainty,
                "error_weight": args.error_weight if args.uncertainty else None,
                "init_onnx": str(args.init_onnx) if args.init_onnx else None, "init_note": args.init_note or None,
                "validation": log[-1] if log else None})
            (args.out / "depth_log.json").write_text(json.dumps(log, indent=1))
    bar.close()
    print(f"depth model written to {args.out} (step {step})", file=sys.stderr)


if __name__ == "__main__":
    main()
