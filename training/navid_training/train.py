"""Train navid's diffusion policy on MCAP episode logs and export a model directory.

    python -m navid_training.train --data /tmp/dataset --out models/navid_default --steps 12000

Resumable: `<out>/checkpoint.pt` is written every `--checkpoint-every` steps and picked up by
the same command. The model directory (`model.safetensors` with the EMA weights and
`model.yaml`) is exported at every checkpoint, so an interrupted run still leaves a usable model.
Multi-GPU users can wrap this module with `torchrun`; see training/README.md.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from .data import is_validation, prepare
from .ddpm import NoiseSchedule
from .export import export_model
from .model import Policy
from .samples import EpisodeSet, Sampler, SamplingConfig, images_to_tensor

PRESETS = {
    # navid's bundled default: compact CNN encoders, a narrower transformer and UNet (≤ 10 MB).
    # The point-goal encoder (width 64) adds 12.7 k parameters.
    "default": dict(d_model=128, heads=4, layers=3, ff_factor=4, widths=(16, 32, 64, 128), step_embed=128,
                    down_dims=(32, 64, 128), kernel_size=3, groups=8, point_goal_hidden=64),
    # A few thousand parameters, for tests of the training loop itself.
    "tiny": dict(d_model=32, heads=4, layers=1, ff_factor=4, widths=(8, 16, 16, 32), step_embed=32,
                 down_dims=(16, 32, 64), kernel_size=3, groups=8, point_goal_hidden=16),
}


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, nargs="+", required=True, help="folders of .mcap logs (or log files)")
    p.add_argument("--out", type=Path, required=True, help="model directory to write")
    p.add_argument("--cache", type=Path, help="decoded-frame cache (default: <out>/cache)")
    p.add_argument("--preset", choices=sorted(PRESETS), default="default")
    p.add_argument("--steps", type=int, default=12000)
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--lr", type=float, default=1e-4)
    p.add_argument("--weight-decay", type=float, default=1e-2)
    p.add_argument("--warmup", type=int, default=500)
    p.add_argument("--alpha", type=float, default=1e-4, help="weight of the distance loss")
    p.add_argument("--ema-max", type=float, default=0.9999)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--image-size", type=int, nargs=2, default=(96, 96), metavar=("W", "H"))
    p.add_argument("--rate-hz", type=float, default=4.0, help="training frame rate")
    p.add_argument("--metric-spacing", type=float, default=0.1, help="metres per waypoint unit")
    p.add_argument("--waypoints", choices=("time", "path"), default=SamplingConfig.waypoints,
                   help="action labels: the expert's positions at the next frames (NoMaD's), or points "
                        "spaced --metric-spacing apart along its future path (they point the way during "
                        "a turn in place)")
    p.add_argument("--turn-share", type=float, default=SamplingConfig.turn_share,
                   help="share of each training batch drawn from the frames where the expert turns in "
                        "place (0: uniform; validation always draws uniformly)")
    p.add_argument("--odom-topic", default="/odom")
    p.add_argument("--point-goal-prob", type=float, default=0.5,
                   help="share of the seen goals given as a point (base_link position) instead of an image")
    p.add_argument("--init", type=Path, metavar="MODEL_DIR",
                   help="start from a model directory's weights (same architecture; parts it lacks, such as "
                        "a point-goal encoder, start fresh); ignored when resuming a checkpoint")
    p.add_argument("--val-fraction", type=float, default=0.05)
    p.add_argument("--val-every", type=int, default=500)
    p.add_argument("--val-batches", type=int, default=16)
    p.add_argument("--checkpoint-every", type=int, default=500)
    p.add_argument("--threads", type=int, default=0, help="torch threads (0: all cores)")
    p.add_argument("--device", default="cpu", help="cpu, cuda or cuda:N (under torchrun: each rank's GPU)")
    p.add_argument("--name", default="navid_default")
    p.add_argument("--stop-after", type=int, default=0,
                   help="checkpoint and stop after this many steps of this run (resume later with the same command)")
    return p.parse_args(argv)


class Ema:
    """Exponential moving average of the weights, decay 1 - (1 + step)^-0.75 capped (NoMaD's)."""

    def __init__(self, model: torch.nn.Module, max_decay: float):
        self.shadow = {k: v.detach().clone() for k, v in model.state_dict().items()}
        self.max_decay = max_decay

    @torch.no_grad()
    def update(self, model, step: int):
        decay = min(self.max_decay, 1.0 - (1.0 + step) ** -0.75)
        for k, v in model.state_dict().items():
            if v.dtype.is_floating_point:
                self.shadow[k].mul_(decay).add_(v.detach(), alpha=1.0 - decay)
            else:
                self.shadow[k].copy_(v)


def lr_factor(step: int, warmup: int, total: int) -> float:
    if step < warmup:
        return (step + 1) / warmup
    progress = (step - warmup) / max(1, total - warmup)
    return 0.5 * (1.0 + math.cos(math.pi * min(1.0, progress)))


def losses(model, schedule, batch, generator, alpha, device=torch.device("cpu")):
    def dev(x):
        return x.to(device, non_blocking=True)

    obs = dev(images_to_tensor(batch["obs"]))
    goal = dev(images_to_tensor(batch["goal"]))
    goal_mask = dev(torch.from_numpy(batch["goal_mask"]))
    actions = torch.from_numpy(batch["actions"])
    valid = dev(torch.from_numpy(batch["action_valid"]).float())
    point_goal = goal_is_point = None
    # The distance head learns from seen image goals only.
    seen = 1.0 - goal_mask.float()
    if "point_goal" in batch:
        point_goal = dev(torch.from_numpy(batch["point_goal"]))
        goal_is_point = dev(torch.from_numpy(batch["goal_is_point"]))
        seen = seen * (1.0 - goal_is_point.float())
    # Noise and timesteps come from the CPU generator, so a seed fixes them on any device.
    noise = torch.randn(actions.shape, generator=generator)
    t = torch.randint(0, schedule.steps, (actions.shape[0],), generator=generator)
    noisy = dev(schedule.add_noise(actions, noise, t))
    dist, pred = model(obs, goal, goal_mask, noisy, dev(t), point_goal, goal_is_point)
    dist_loss = ((dist - dev(torch.from_numpy(batch["distance"]))) ** 2 * seen).sum() / seen.sum().clamp(min=1.0)
    per_sample = F.mse_loss(pred, dev(noise), reduction="none").mean(dim=(1, 2))
    diffusion_loss = (per_sample * valid).sum() / valid.sum().clamp(min=1.0)
    return alpha * dist_loss + (1 - alpha) * diffusion_loss, dist_loss, diffusion_loss


@torch.no_grad()
def validate(model, schedule, sampler, args, device):
    """Fixed samples, noise and timesteps, so numbers compare across steps and runs."""
    rng = np.random.default_rng(12345)
    g = torch.Generator().manual_seed(12345)
    totals = np.zeros(2)
    for _ in range(args.val_batches):
        _, d, m = losses(model, schedule, sampler.batch(rng, args.batch), g, args.alpha, device)
        totals += (d.item(), m.item())
    return totals / args.val_batches


def main(argv=None):
    args = parse_args(argv)
    torch.set_flush_denormal(True)  # denormals make CPU training several times slower
    if args.threads:
        torch.set_num_threads(args.threads)
    # Under torchrun (WORLD_SIZE > 1) every rank trains on its own draws and DDP averages the
    # gradients; rank 0 alone writes checkpoints, logs and the model.
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    device = torch.device(args.device)
    if world > 1:
        if device.type == "cuda":
            device = torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))
            torch.cuda.set_device(device)
        torch.distributed.init_process_group("nccl" if device.type == "cuda" else "gloo")
    main_rank = rank == 0
    args.out.mkdir(parents=True, exist_ok=True)
    cache = args.cache or args.out / "cache"
    size = tuple(args.image_size)
    cached, skipped = prepare(args.data, cache, size, args.rate_hz, args.odom_topic)
    for log, why in skipped:
        print(f"skipped {log}: {why}", file=sys.stderr)
    train_paths = [p for p in cached if not is_validation(p.name.rsplit("-", 1)[0], args.val_fraction)]
    val_paths = [p for p in cached if is_validation(p.name.rsplit("-", 1)[0], args.val_fraction)]
    if not train_paths or not val_paths:
        raise SystemExit(f"need logs for both splits: {len(train_paths)} train, {len(val_paths)} validation")
    arch = PRESETS[args.preset]
    point_goal_prob = args.point_goal_prob if arch.get("point_goal_hidden") else 0.0
    sampling = SamplingConfig(metric_spacing_m=args.metric_spacing, point_goal_prob=point_goal_prob,
                              waypoints=args.waypoints, turn_share=args.turn_share)
    train = Sampler(EpisodeSet(train_paths), sampling)
    # Validation draws as the data lies, so its losses compare across --turn-share values.
    val = Sampler(EpisodeSet(val_paths), replace(sampling, turn_share=0.0))
    print(f"{len(train_paths)} training logs ({len(train)} samples, {len(train.turn_in_place)} turning in place), "
          f"{len(val_paths)} validation logs ({len(val)} samples)", file=sys.stderr)

    torch.manual_seed(args.seed)
    model = Policy(**arch).to(device)
    if args.init:
        init_from_model_dir(model, args.init)
    schedule = NoiseSchedule()
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=args.weight_decay)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: lr_factor(s, args.warmup, args.steps))
    ema = Ema(model, args.ema_max)
    rng = np.random.default_rng(args.seed + rank)
    gen = torch.Generator().manual_seed(args.seed + rank)
    step, log_rows, train_time = 0, [], 0.0
    ckpt_path = args.out / "checkpoint.pt"
    if ckpt_path.exists():
        ckpt = torch.load(ckpt_path, weights_only=False, map_location=device)
        # A checkpoint from before a sampling field existed was trained with that field's default.
        trained_with = {**asdict(SamplingConfig()), **ckpt["sampling"]}
        if ckpt["arch"] != arch or trained_with != asdict(sampling):
            raise SystemExit(f"{ckpt_path} was trained with another configuration; move it away to start over")
        model.load_state_dict(ckpt["model"])
        ema.shadow = ckpt["ema"]
        opt.load_state_dict(ckpt["opt"])
        sched.load_state_dict(ckpt["sched"])
        if world == 1:  # ranks draw their own streams; a single process resumes its exactly
            rng.bit_generator.state = ckpt["rng"]
            gen.set_state(ckpt["gen"].cpu())
        step, log_rows, train_time = ckpt["step"], ckpt["log"], ckpt["train_time_s"]
        print(f"resumed from {ckpt_path} at step {step}", file=sys.stderr)

    from tqdm import tqdm

    def save():
        if not main_rank:
            return
        torch.save({"arch": arch, "sampling": asdict(sampling), "model": model.state_dict(), "ema": ema.shadow,
                    "opt": opt.state_dict(), "sched": sched.state_dict(), "rng": rng.bit_generator.state,
                    "gen": gen.get_state(), "step": step, "log": log_rows, "train_time_s": train_time},
                   ckpt_path.with_suffix(".partial"))
        ckpt_path.with_suffix(".partial").rename(ckpt_path)
        write_log(args.out / "train_log.csv", log_rows)
        export_model(args.out, args.name, ema.shadow, arch, sampling, size, training={
            "command": "python -m navid_training.train " + " ".join(sys.argv[1:] if argv is None else argv),
            "data": [str(d) for d in args.data], "logs": {"train": len(train_paths), "validation": len(val_paths)},
            "steps": step, "batch": args.batch, "seed": args.seed, "train_time_s": round(train_time, 1),
            "validation": log_rows[-1] if log_rows else None,
        }, rate_hz=args.rate_hz)

    bar = tqdm(total=args.steps, initial=step, desc="train", unit="step", disable=not main_rank,
               mininterval=1 if sys.stderr.isatty() else 30)
    model.train()
    trained = model
    if world > 1:
        from torch.nn.parallel import DistributedDataParallel

        trained = DistributedDataParallel(model, device_ids=[device.index] if device.type == "cuda" else None)
    window = []
    last = min(args.steps, step + args.stop_after) if args.stop_after else args.steps
    while step < last:
        t0 = time.perf_counter()
        loss, dist_loss, diff_loss = losses(trained, schedule, train.batch(rng, args.batch), gen, args.alpha, device)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        ema.update(model, step)
        step += 1
        train_time += time.perf_counter() - t0
        window.append((diff_loss.item(), dist_loss.item()))
        bar.update(1)
        bar.set_postfix(diffusion=f"{np.mean([w[0] for w in window[-50:]]):.4f}",
                        distance=f"{np.mean([w[1] for w in window[-50:]]):.2f}", refresh=False)
        if main_rank and (step % args.val_every == 0 or step == args.steps):
            shadow_model = Policy(**arch).to(device)
            shadow_model.load_state_dict(ema.shadow)
            shadow_model.eval()
            vd, vm = validate(shadow_model, schedule, val, args, device)
            log_rows.append({"step": step, "train_diffusion": float(np.mean([w[0] for w in window])),
                             "train_distance": float(np.mean([w[1] for w in window])), "val_diffusion": float(vm),
                             "val_distance": float(vd), "lr": sched.get_last_lr()[0],
                             "train_time_s": round(train_time, 1)})
            window = []
            bar.write(json.dumps(log_rows[-1]))
        if step % args.checkpoint_every == 0 or step in (args.steps, last):
            save()
    bar.close()
    if not (args.out / "model.safetensors").exists():
        save()
    if world > 1:
        torch.distributed.destroy_process_group()
    if main_rank:
        print(f"model written to {args.out} (step {step} of {args.steps})", file=sys.stderr)


def init_from_model_dir(model: Policy, path: Path):
    """Copy a model directory's weights into `model`; every tensor of the directory must fit."""
    from safetensors.torch import load_file

    state = {k.removeprefix("module."): v for k, v in load_file(str(path / "model.safetensors")).items()}
    own = model.state_dict()
    wrong = [k for k, v in state.items() if k not in own or own[k].shape != v.shape]
    if wrong:
        raise SystemExit(f"{path} does not fit this architecture: {wrong[:5]}")
    model.load_state_dict(state, strict=False)
    fresh = sorted({k.rsplit(".", 2)[0] for k in own if k not in state and not k.endswith("pos_enc")})
    print(f"initialised from {path}; starting fresh: {fresh or 'nothing'}", file=sys.stderr)


def write_log(path: Path, rows):
    if not rows:
        return
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


if __name__ == "__main__":
    main()
