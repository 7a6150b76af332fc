"""Episode logs → training arrays.

Reads navid's MCAP episode bags (or any rosbag2 MCAP with a camera and odometry) with the
`mcap` + `mcap-ros2-support` packages, resamples the camera to the training rate, resizes each
frame to the network's input size and takes the robot pose at each kept frame from odometry
(linear interpolation, yaw unwrapped). One `.npz` per log is cached, so preparing is resumable
and a second training run reads no MCAP at all.
"""
from __future__ import annotations

import hashlib
import io
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

IMAGE_TOPICS = ("/camera/image_raw/compressed", "/camera/image_raw")
ODOM_TOPIC = "/odom"
CACHE_VERSION = 1


class DataError(Exception):
    """A log that cannot give training data, with the reason."""


@dataclass
class Episode:
    name: str
    frames: np.ndarray  # (N, H, W, 3) uint8
    poses: np.ndarray  # (N, 3) float64: x, y, yaw in the odometry frame
    stamps: np.ndarray  # (N,) float64 seconds


def stamp_seconds(header) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def yaw_from_quaternion(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def decode_image(msg, compressed: bool) -> Image.Image:
    if compressed:
        return Image.open(io.BytesIO(bytes(msg.data))).convert("RGB")
    channels = {"rgb8": 3, "bgr8": 3, "mono8": 1}.get(msg.encoding)
    if channels is None:
        raise DataError(f"image encoding {msg.encoding!r} is not supported (rgb8, bgr8, mono8)")
    data = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    rows = data[: msg.height * msg.step].reshape(msg.height, msg.step)[:, : msg.width * channels]
    pixels = rows.reshape(msg.height, msg.width, channels)
    if msg.encoding == "bgr8":
        pixels = pixels[:, :, ::-1]
    if channels == 1:
        pixels = np.repeat(pixels, 3, axis=2)
    return Image.fromarray(np.ascontiguousarray(pixels), "RGB")


def resize_frame(image: Image.Image, size: tuple[int, int]) -> np.ndarray:
    """(width, height) → (H, W, 3) uint8. Bilinear with antialiasing (PIL), as at inference."""
    return np.asarray(image.resize(size, Image.BILINEAR), dtype=np.uint8)


def interpolate_poses(odom_t: np.ndarray, odom_xyyaw: np.ndarray, at: np.ndarray) -> np.ndarray:
    yaw = np.unwrap(odom_xyyaw[:, 2])
    cols = [np.interp(at, odom_t, odom_xyyaw[:, 0]), np.interp(at, odom_t, odom_xyyaw[:, 1]), np.interp(at, odom_t, yaw)]
    return np.stack(cols, axis=1)


def read_episode(path: Path, size: tuple[int, int], rate_hz: float, odom_topic: str = ODOM_TOPIC) -> Episode:
    """Frames at `rate_hz` (the first frame at or after each tick of the log's clock)."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    frames, stamps, odom_t, odom_p = [], [], [], []
    next_tick = None
    period = 1.0 / rate_hz
    try:
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            topics = [*IMAGE_TOPICS, odom_topic]
            image_topic = None
            for _schema, channel, _message, msg in reader.iter_decoded_messages(topics=topics, log_time_order=True):
                if channel.topic == odom_topic:
                    p = msg.pose.pose
                    odom_t.append(stamp_seconds(msg.header))
                    odom_p.append((p.position.x, p.position.y, yaw_from_quaternion(p.orientation)))
                    continue
                # One camera topic per log: the first that appears.
                image_topic = image_topic or channel.topic
                if channel.topic != image_topic:
                    continue
                t = stamp_seconds(msg.header)
                if next_tick is not None and t < next_tick - 1e-6:
                    continue
                next_tick = t if next_tick is None else next_tick
                while next_tick <= t + 1e-6:
                    next_tick += period
                frames.append(resize_frame(decode_image(msg, channel.topic.endswith("compressed")), size))
                stamps.append(t)
    except (McapError, OSError, ValueError, KeyError) as e:
        raise DataError(f"{path}: {e}") from e
    if len(frames) < 2:
        raise DataError(f"{path}: fewer than two camera frames on {IMAGE_TOPICS}")
    if len(odom_t) < 2:
        raise DataError(f"{path}: fewer than two messages on {odom_topic}")
    order = np.argsort(odom_t, kind="stable")
    poses = interpolate_poses(np.asarray(odom_t)[order], np.asarray(odom_p)[order], np.asarray(stamps))
    return Episode(path.stem, np.stack(frames), poses, np.asarray(stamps))


def cache_key(path: Path, size, rate_hz, odom_topic) -> str:
    st = path.stat()
    text = json.dumps([CACHE_VERSION, path.name, st.st_size, int(st.st_mtime), list(size), rate_hz, odom_topic])
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def save_npz_atomically(target: Path, **arrays):
    """Write through a per-process partial file and rename, so a killed run (or two torchrun
    ranks racing) never leaves a half-written cache entry."""
    tmp = target.with_name(f"{target.stem}.{os.getpid()}.partial.npz")
    np.savez(tmp, **arrays)
    tmp.rename(target)


def _prepare_one(args):
    path, cache_dir, size, rate_hz, odom_topic = args
    out = cache_dir / f"{path.stem}-{cache_key(path, size, rate_hz, odom_topic)}.npz"
    if out.exists():
        return str(out), None
    try:
        ep = read_episode(path, size, rate_hz, odom_topic)
    except DataError as e:
        return None, str(e)
    save_npz_atomically(out, frames=ep.frames, poses=ep.poses, stamps=ep.stamps)
    return str(out), None


def list_logs(data_dirs: list[Path]) -> list[Path]:
    logs = []
    for d in data_dirs:
        if d.is_file():
            logs.append(d)
        else:
            logs.extend(sorted(d.glob("*.mcap")))
    if not logs:
        raise DataError(f"no .mcap logs in {', '.join(map(str, data_dirs))}")
    return logs


def prepare(data_dirs: list[Path], cache_dir: Path, size, rate_hz: float, odom_topic=ODOM_TOPIC, workers: int = 2):
    """Cache every log; returns (cached npz paths in log order, skipped logs with reasons)."""
    from multiprocessing import Pool

    from tqdm import tqdm

    cache_dir.mkdir(parents=True, exist_ok=True)
    logs = list_logs(data_dirs)
    jobs = [(p, cache_dir, tuple(size), rate_hz, odom_topic) for p in logs]
    cached, skipped = [], []
    with Pool(workers) as pool:
        for (log, *_), (out, err) in zip(jobs, tqdm(pool.imap(_prepare_one, jobs, chunksize=4), total=len(jobs),
                                                   desc="prepare logs", unit="log")):
            if err:
                skipped.append((str(log), err))
            else:
                cached.append(Path(out))
    return cached, skipped


def is_validation(name: str, fraction: float) -> bool:
    """A stable split by episode name: the same logs are held out on every run and machine."""
    h = int(hashlib.sha1(name.encode()).hexdigest()[:8], 16)
    return h < fraction * 0x1_0000_0000
