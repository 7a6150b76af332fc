#!/usr/bin/env python3
"""Score the visual compass offline on the logs of a `navid eval` image-goal folder.

For every third camera frame of each run, against every map node within 2 m ahead of the true
pose whose heading differs from the robot's by under 0.5 rad, the compass reading (the same
rule as navid_core::compass, at the planner's 96x96 input: grey levels normalised, mean
absolute difference at every shift up to 22 deg each way, parabola refinement) is compared with
the true heading difference from the simulator's /sim/pose and the map poses of topomap.yaml.

    python3 tools/score_compass.py EVAL_DIR      # needs numpy, pillow, pyyaml, mcap
"""
import glob
import math
import struct
import sys

import numpy as np
import yaml
from mcap.reader import make_reader
from PIL import Image

SIZE = 96
HFOV_DEG = 90.0
MAX_SHIFT_DEG = 22.0
FOCAL_PX = 0.5 * SIZE / math.tan(math.radians(HFOV_DEG) / 2)
MAX_SHIFT_PX = round(FOCAL_PX * math.tan(math.radians(MAX_SHIFT_DEG)))


class Cdr:
    """Just enough of a little-endian CDR reader for Image and PoseStamped."""

    def __init__(self, data):
        self.b, self.o = data, 4

    def align(self, n):
        self.o += (-(self.o - 4)) % n

    def scalar(self, fmt, size):
        self.align(size)
        v = struct.unpack_from("<" + fmt, self.b, self.o)[0]
        self.o += size
        return v

    def u32(self):
        return self.scalar("I", 4)

    def i32(self):
        return self.scalar("i", 4)

    def f64(self):
        return self.scalar("d", 8)

    def string(self):
        n = self.u32()
        v = self.b[self.o:self.o + n - 1].decode()
        self.o += n
        return v

    def stamp(self):
        return self.i32() + self.u32() * 1e-9


def image(data):
    r = Cdr(data)
    t = r.stamp()
    r.string()
    h, w = r.u32(), r.u32()
    r.string()
    r.o += 1
    r.u32()
    n = r.u32()
    return t, np.frombuffer(data[r.o:r.o + n], np.uint8).reshape(h, w, -1)[..., :3]


def pose(data):
    r = Cdr(data)
    t = r.stamp()
    r.string()
    x, y, _ = r.f64(), r.f64(), r.f64()
    qx, qy, qz, qw = r.f64(), r.f64(), r.f64(), r.f64()
    return t, (x, y, math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz)))


def grey(rgb):
    small = np.array(Image.fromarray(rgb).resize((SIZE, SIZE), Image.BILINEAR)).astype(np.float32)
    g = small.mean(-1)
    return (g - g.mean()) / max(float(g.std()), 1e-3)


def compass(cur, ref):
    w = cur.shape[1]
    errors = []
    for s in range(-MAX_SHIFT_PX, MAX_SHIFT_PX + 1):
        a = cur[:, s:] if s >= 0 else cur[:, :w + s]
        b = ref[:, :w - s] if s >= 0 else ref[:, -s:]
        errors.append(np.abs(a - b).mean())
    errors = np.array(errors)
    k = int(errors.argmin())
    if k in (0, len(errors) - 1):
        return None
    a, b, c = errors[k - 1], errors[k], errors[k + 1]
    offset = 0.5 * (a - c) / (a - 2 * b + c) if a - 2 * b + c > 0 else 0.0
    return -math.atan((k - MAX_SHIFT_PX + offset) / FOCAL_PX)


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def main(folder):
    rows = []
    for run in sorted(glob.glob(folder + "/trials/*image*")):
        index = yaml.safe_load(open(run + "/topomap/topomap.yaml"))
        nodes = [(n["map"], grey(np.array(Image.open(run + "/topomap/" + n["image"]).convert("RGB"))))
                 for n in index["nodes"]]
        frames, poses = [], []
        with open(run + "/guided.mcap", "rb") as f:
            for _, channel, message in make_reader(f).iter_messages(topics=["/camera/image_raw", "/sim/pose"]):
                (frames if channel.topic == "/camera/image_raw" else poses).append(message.data)
        poses = [pose(p) for p in poses]
        stamps = np.array([p[0] for p in poses])
        for data in frames[::3]:
            t, rgb = image(data)
            x, y, yaw = poses[int(np.abs(stamps - t).argmin())][1]
            view = grey(rgb)
            for (nx, ny, nyaw), node in nodes:
                ahead = abs(wrap(math.atan2(ny - y, nx - x) - yaw)) <= math.pi / 2
                turn = wrap(nyaw - yaw)
                if math.hypot(nx - x, ny - y) > 2.0 or not ahead or abs(turn) > 0.5:
                    continue
                reading = compass(view, node)
                if reading is not None:
                    rows.append((turn, reading, "outdoor" in run))
    turn, reading, outdoor = (np.array(c) for c in zip(*rows))
    error = np.abs(reading - turn)
    print(f"{len(rows)} frame-node pairs; error of the reading (rad): median {np.median(error):.3f}, "
          f"90th percentile {np.percentile(error, 90):.3f}; reading 0 instead: median {np.median(np.abs(turn)):.3f}")
    for name, mask in (("indoor", ~outdoor), ("outdoor", outdoor)):
        print(f"  {name}: {mask.sum()} pairs, median {np.median(error[mask]):.3f}, "
              f"90th percentile {np.percentile(error[mask], 90):.3f}")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
