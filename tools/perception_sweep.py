#!/usr/bin/env python3
"""Replay recorded runs' camera through depth_node and costmap_node with other parameters.

Each log's /camera/image_raw, /camera/camera_info, /odom, /tf, /tf_static and /sim/pose are
replayed in lockstep (every camera frame waits for the cost grid stamped like it) through
`depth_node` (with the given parameters) and `costmap_node` (pose_tolerance_s 0), and recorded
as OUT/trials/<trial>/guided.mcap beside a copy of the trial's world.yaml / guided.launch.yaml,
so that `navid costmap score` scores the maps over exactly the same drives:

    python3 tools/perception_sweep.py --out /tmp/sweep/dis030 --depth "max_disagreement: 0.03" \\
        eval_quick/trials/*_00[0-5]/guided.mcap
    (cd /tmp/sweep/dis030 && NAVID_HOME=$PWD/../.. navid costmap score trials/*/guided.mcap)

With no --depth the replay reproduces the runs' own maps (the eval records them the same way).
Each log gets its own ROS domain (from --domain-id up), so replays never hear each other.
Run from the repository root; `navid` is taken from --navid.
"""
import argparse
import concurrent.futures
import os
import shutil
import subprocess
import sys

import yaml


def launch_config(log, record, domain, depth_params):
    depth = {"model": "models/navid_depth", "image_qos": "reliable", "drop_frames": False}
    depth.update(depth_params)
    return {
        "env": {"ROS_LOCALHOST_ONLY": "1", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": str(domain)},
        "nodes": [
            {"kind": "record", "name": "recorder", "params": {
                "output": record, "topics": ["/depth/image", "/costmap", "/sim/pose", "/tf_static", "/camera/camera_info"]}},
            {"kind": "depth", "name": "depth", "params": depth},
            {"kind": "costmap", "name": "costmap", "params": {"depth_qos": "reliable", "drop_frames": False, "pose_tolerance_s": 0.0}},
            {"kind": "replay", "name": "replay", "required": True, "params": {
                "bag": os.path.abspath(log), "wait_for_subscribers_s": 15.0, "lockstep_timeout_s": 15.0,
                "topics": ["/camera/image_raw", "/camera/camera_info", "/odom", "/tf", "/tf_static", "/sim/pose"],
                "lockstep_inputs": ["/camera/image_raw"], "lockstep_outputs": ["/costmap/grid"]}},
        ],
    }


def replay_one(navid, out, index, log, domain, depth_params):
    trial = os.path.basename(os.path.dirname(os.path.abspath(log)))
    folder = os.path.join(out, "trials", trial)
    os.makedirs(folder, exist_ok=True)
    for name in ("world.yaml", "guided.launch.yaml"):
        source = os.path.join(os.path.dirname(log), name)
        if os.path.exists(source):
            shutil.copy(source, os.path.join(folder, name))
    record = os.path.join(folder, "guided.mcap")
    if os.path.exists(record):
        return record, "kept"
    config = os.path.join(folder, "replay.launch.yaml")
    with open(config, "w") as f:
        yaml.safe_dump(launch_config(log, record + ".part", domain + index, depth_params), f)
    done = subprocess.run([navid, "launch", config], capture_output=True, text=True, timeout=900)
    if done.returncode != 0 or not os.path.exists(record + ".part"):
        return record, f"failed (exit {done.returncode}): {done.stderr[-400:]}"
    os.rename(record + ".part", record)  # only a finished replay counts, so a rerun resumes
    return record, "replayed"


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("logs", nargs="+")
    p.add_argument("--out", required=True)
    p.add_argument("--depth", default="", help='depth_node parameters as YAML mapping entries, e.g. "max_disagreement: 0.03"')
    p.add_argument("--navid", default="navid")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--domain-id", type=int, default=150)
    a = p.parse_args()
    depth_params = yaml.safe_load("{" + a.depth + "}") or {}
    if not isinstance(depth_params, dict):
        sys.exit(f"--depth must be mapping entries, got {a.depth!r}")
    with concurrent.futures.ThreadPoolExecutor(a.jobs) as pool:
        jobs = [pool.submit(replay_one, a.navid, a.out, i, log, a.domain_id, depth_params) for i, log in enumerate(a.logs)]
        results = [j.result() for j in jobs]
    failed = [(r, s) for r, s in results if s.startswith("failed")]
    for record, status in failed:
        print(f"{record}: {status}", file=sys.stderr)
    print(f"{len(results) - len(failed)} of {len(results)} logs in {a.out}/trials")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
