"""Write a model directory's MODEL_CARD.md and loss-curve PNG from what training and evaluation
recorded: model.yaml (architecture, command, steps, time), train_log.csv, the training data's
dataset.json, and the JSON of `navid model eval`.

    python -m navid_training.model_card models/navid_default --log /tmp/run/train_log.csv \
        --dataset /tmp/dataset/dataset.json --eval eval.json --eval-command "navid model eval ..."
"""
from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import yaml
from PIL import Image, ImageDraw


def dataset_command(dataset: dict) -> str:
    """The `navid dataset generate ...` command of a dataset.json, without the binary's path."""
    command = dataset["command"]
    at = command.find(" dataset generate")
    return "navid" + command[at:] if at >= 0 else command


def repo_relative(text: str) -> str:
    """`text` with this checkout's absolute path removed, so cards read the same on any machine."""
    return text.replace(str(Path(__file__).resolve().parents[2]) + "/", "")


def loss_plot(rows, path: Path, width=640, height=300):
    """Validation and training diffusion loss over steps (log scale), drawn with Pillow."""
    import math

    img = Image.new("RGB", (width, height), "white")
    d = ImageDraw.Draw(img)
    left, right, top, bottom = 60, width - 20, 20, height - 40
    steps = [int(r["step"]) for r in rows]
    series = {"validation": [float(r["val_diffusion"]) for r in rows],
              "training": [float(r["train_diffusion"]) for r in rows]}
    values = [v for s in series.values() for v in s if v > 0]
    lo, hi = math.log10(min(values)), math.log10(max(values))
    hi = hi if hi > lo else lo + 1

    def xy(step, v):
        x = left + (right - left) * (step - 0) / max(1, max(steps))
        y = bottom - (bottom - top) * (math.log10(max(v, 1e-9)) - lo) / (hi - lo)
        return x, y

    d.rectangle([left, top, right, bottom], outline=(120, 120, 120))
    for e in range(math.floor(lo), math.ceil(hi) + 1):
        for m in (1, 2, 5):
            v = m * 10 ** e
            if lo <= math.log10(v) <= hi:
                _, y = xy(0, v)
                d.line([left, y, right, y], fill=(230, 230, 230))
                d.text((5, y - 6), f"{v:g}", fill=(60, 60, 60))
    for s in range(0, max(steps) + 1, max(1000, (max(steps) // 8) // 1000 * 1000)):
        x, _ = xy(s, 1)
        d.text((x - 12, bottom + 6), f"{s}", fill=(60, 60, 60))
    colours = {"validation": (200, 40, 40), "training": (40, 90, 200)}
    for i, (name, vals) in enumerate(series.items()):
        pts = [xy(s, v) for s, v in zip(steps, vals)]
        if len(pts) > 1:
            d.line(pts, fill=colours[name], width=2)
        d.text((right - 190, top + 8 + 14 * i), f"{name} diffusion loss", fill=colours[name])
    d.text((left, bottom + 22), "training step", fill=(60, 60, 60))
    img.save(path)


def point_goal_text(doc: dict) -> str:
    pg = doc.get("point_goal")
    if not pg:
        return ""
    return (f" or a point goal (its base_link position as bearing and distance, capped at {pg['range_m']:g} m, "
            f"through an MLP of width {pg['hidden']} into the goal token)")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("model", type=Path)
    p.add_argument("--log", type=Path, required=True, help="train_log.csv of the run")
    p.add_argument("--dataset", type=Path, help="dataset.json of the training data")
    p.add_argument("--eval", type=Path, help="JSON written by `navid model eval --json`")
    p.add_argument("--eval-command", default="")
    p.add_argument("--eval-dataset", type=Path, help="dataset.json of the evaluation logs")
    p.add_argument("--earlier-stage", action="append", default=[], metavar="TEXT",
                   help="a line on how the weights this run started from (--init) were trained (repeatable)")
    args = p.parse_args(argv)

    doc = yaml.safe_load((args.model / "model.yaml").read_text())
    tr = doc.get("training", {})
    rows = list(csv.DictReader(args.log.open()))
    loss_plot(rows, args.model / "loss.png")
    size_mb = (args.model / "model.safetensors").stat().st_size / 1e6
    out = [f"# Model card: {doc['name']}", ""]
    out += ["navid's bundled diffusion policy: NoMaD's architecture with compact CNN image encoders, trained",
            "by navid's own PyTorch package on expert episodes from navid's simulator (training worlds only).", ""]
    enc = doc["encoder"]
    path_labels = doc.get("waypoint_labels") == "path"  # absent: NoMaD's time labels
    out += ["## Architecture", "",
            f"- Inputs: {doc['image_size'][0]}x{doc['image_size'][1]} RGB, context {doc['context_size']} (+ the current frame), "
            f"goal image{point_goal_text(doc)}; output {doc['trajectory_length']} waypoints x "
            f"{doc['metric_waypoint_spacing_m']} m per unit, "
            + ("points along the expert's future path (`--waypoints path`)."
               if path_labels else "the expert's positions at the next frames (NoMaD's)."),
            f"- Encoders: {enc['kind']} {enc.get('widths', '')}; transformer d {doc['d_model']}, {doc['heads']} heads, "
            f"{doc['layers']} layers, feed-forward {doc['ff_dim']}; UNet down dims {doc['unet']['down_dims']}, "
            f"step embedding {doc['unet']['step_embed_dim']}.",
            f"- Weights: model.safetensors, {size_mb:.1f} MB (float32, EMA).", ""]
    out += ["## Training", ""]
    if args.dataset and args.dataset.exists():
        ds = json.loads(args.dataset.read_text())
        out += [f"- Data: `{dataset_command(ds)}`: {ds['episodes']} episodes over "
                f"{len(ds['worlds'])} training worlds ({', '.join(ds['worlds'])}), {ds['images']} frames, "
                f"{ds['sim_hours']:.1f} h of robot time; {tr.get('logs', {}).get('validation', '?')} episodes held out "
                "for validation (by name hash)."]
    out += [f"- Started from: {line}" for line in args.earlier_stage]
    out += [f"- Command: `{tr.get('command', '?')}`",
            f"- {tr.get('steps', '?')} steps at batch {tr.get('batch', '?')}, seed {tr.get('seed', '?')}, "
            f"{float(tr.get('train_time_s', 0)) / 60:.0f} min of training on a 2-core CPU machine (no GPU).",
            "", "![loss](loss.png)", "",
            "| step | train diffusion | validation diffusion | validation distance (MSE, steps²) |", "|---|---|---|---|"]
    pick = [r for r in rows if int(r["step"]) % 1000 == 0] or rows
    if rows and pick[-1] is not rows[-1]:
        pick.append(rows[-1])
    for r in pick:
        out.append(f"| {r['step']} | {float(r['train_diffusion']):.4f} | {float(r['val_diffusion']):.4f} | "
                   f"{float(r['val_distance']):.2f} |")
    out.append("")
    if args.eval and args.eval.exists():
        ev = json.loads(args.eval.read_text())
        out += ["## Offline score on the evaluation worlds", ""]
        if args.eval_dataset and args.eval_dataset.exists():
            eds = json.loads(args.eval_dataset.read_text())
            out += [f"Logs: `{dataset_command(eds)}` ({eds['episodes']} expert episodes in "
                    f"{', '.join(eds['worlds'])}, never seen in training)."]
        out += [f"Command: `{args.eval_command}`", "",
                f"At every 4th frame ({ev['cycles']} cycles) {ev['samples_per_cycle']} unguided samples with the goal "
                "hidden and 8 with the goal (the frame 8 steps ahead) seen"
                + (" (as an image, and as a point: that frame's position; and the episode's last position as a point)"
                   if "point_near" in ev else "")
                + (", against the points along the expert's next 0.8 m of path (the model's labels):"
                   if path_labels else ", against the expert's next 8 positions:"), "",
                "| samples | count | endpoint error (m) | best of N (m) | collide with the true geometry |",
                "|---|---|---|---|---|"]
        for name, key in (("unguided, goal hidden", "explore"), ("unguided, goal image seen", "goal"),
                          ("unguided, point goal (the goal frame's position)", "point_near"),
                          ("unguided, point goal (the episode's end)", "point_final"),
                          ("expert's own future", "expert"),
                          ("goal image seen, where the expert turns in place (against the way it then drives)",
                           "turn_in_place")):
            if key not in ev:
                continue
            s = ev[key]
            out.append(f"| {name} | {s['samples']} | {s['endpoint_error_m']:.3f} | {s['best_of_n_endpoint_error_m']:.3f} "
                       f"| {100 * s['collision_share']:.1f} % |")
        loc = ev.get("localisation")
        if loc:
            out += ["", f"Localisation as topomap_node does it (each log a map with a node every "
                    f"{loc['node_spacing_s']:.1f} s; at each cycle the distance head ranks the nodes within "
                    f"{loc['window_radius']} of the node truly nearest the robot): the true node ranked first in "
                    f"{100 * loc['first_share']:.0f} % of {loc['cycles']} cycles, within one node in "
                    f"{100 * loc['within_one_share']:.0f} %."]
        out += ["", f"Distance head: mean absolute error {ev['distance_mae_steps']:.2f} steps on the seen goals. "
                f"Network work {ev['network_ms_per_cycle']:.1f} ms per cycle in candle (every goal mode above: one "
                f"encode and 10 UNet steps at batch {ev['samples_per_cycle']} each, on 2 cores).", ""]
    out += ["## Limits", "",
            "- Trained on simulated worlds only (procedural textures, ray-cast rendering); expect a domain gap on "
            "real cameras. Train on your own logs with the same command.",
            "- Unguided samples do collide at the rate above; navid's planner adds the paper's cost guidance from "
            "the TSDF cost map and a selector on top.", ""]
    (args.model / "MODEL_CARD.md").write_text(repo_relative("\n".join(out)))
    print(f"wrote {args.model / 'MODEL_CARD.md'} and loss.png")


if __name__ == "__main__":
    main()
