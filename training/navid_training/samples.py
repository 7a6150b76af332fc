"""Training samples as NoMaD draws them, from cached episodes.

For frame i of an episode: the context frames i-C..i (oldest first), the next `horizon` robot
positions in the robot frame at i divided by the metric waypoint spacing, a goal frame 0..max_goal
steps ahead on the same episode (the label is that step count) or, with `negative_prob`, a frame
of another episode (label `max_goal`), and a goal mask drawn with `goal_mask_prob`. Positions past
the end of an episode repeat the last one: the robot stopped there.

`waypoints` says which future positions label the actions: `time` (NoMaD's) takes the positions
at the next `horizon` frames; `path` takes the points `k * metric_spacing_m` metres along the
expert's future path (k = 1..horizon). They agree while the expert drives at one spacing per
frame, but while it turns in place — at the start of every episode, towards its route — the time
labels are all zero and say nothing about where to go, and the path labels point the way it will
drive.

With `point_goal_prob`, that share of the samples whose goal is seen get a point goal instead of
the image: the robot's position at a later frame of the same episode, in the robot frame at i
(metres), up to `max_goal` steps ahead or, with `point_goal_far_prob`, anywhere up to the
episode's end (the expert's final goal), so near and far goals are both seen.

With `turn_share`, that share of each randomly drawn batch comes from the frames where the expert
turns in place (it drives under `TURN_MAX_TRAVEL_M` while turning more than `TURN_MIN_YAW_RAD`
over the next `TURN_LOOKAHEAD` frames). They are about 5 % of the frames but are where every
image route starts, and drawn uniformly the policy learns to drive straight off instead.

Batches are gathered with numpy fancy indexing from one array of all frames, so no worker
processes compete with the two training threads.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

TURN_LOOKAHEAD = 4
TURN_MAX_TRAVEL_M = 0.05
TURN_MIN_YAW_RAD = 0.2

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


@dataclass
class SamplingConfig:
    context_size: int = 3
    horizon: int = 8
    max_goal: int = 20
    negative_prob: float = 0.1
    goal_mask_prob: float = 0.5
    point_goal_prob: float = 0.0
    point_goal_far_prob: float = 0.5
    metric_spacing_m: float = 0.1
    waypoints: str = "path"
    # Share of each drawn batch taken from turn-in-place frames (0: every frame equally likely).
    turn_share: float = 0.0
    action_min: tuple = (-2.5, -4.0)
    action_max: tuple = (5.0, 4.0)


def normalised_deltas(waypoints: np.ndarray, amin, amax) -> np.ndarray:
    """(..., T, 2) waypoints in spacing units → deltas from the origin scaled to [-1, 1]."""
    zero = np.zeros_like(waypoints[..., :1, :])
    deltas = np.diff(np.concatenate([zero, waypoints], axis=-2), axis=-2)
    amin, amax = np.asarray(amin), np.asarray(amax)
    return (deltas - amin) / (amax - amin) * 2.0 - 1.0


def in_robot_frame(pose: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Positions `xy` (..., 2) in the frame of robot poses `pose` (..., 3: x, y, yaw), broadcast."""
    d = xy - pose[..., :2]
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)


class EpisodeSet:
    """All frames of a list of cached episodes, concatenated."""

    def __init__(self, npz_paths: list[Path]):
        if not npz_paths:
            raise ValueError("no episodes")
        frames, poses, starts, names = [], [], [0], []
        arcs = []
        for p in npz_paths:
            with np.load(p) as z:
                frames.append(z["frames"])
                poses.append(z["poses"])
            steps = np.hypot(*np.diff(poses[-1][:, :2], axis=0).T)
            arcs.append(np.concatenate([[0.0], np.cumsum(steps)]))
            starts.append(starts[-1] + len(frames[-1]))
            names.append(Path(p).name.rsplit("-", 1)[0])
        self.frames = np.concatenate(frames)
        self.poses = np.concatenate(poses)
        # Distance driven since the episode's first frame (non-decreasing within an episode).
        self.arc = np.concatenate(arcs)
        self.starts = np.asarray(starts[:-1])
        self.ends = np.asarray(starts[1:])
        self.names = names

    def __len__(self):
        return len(self.names)


def positions_along_path(ep: EpisodeSet, cur: np.ndarray, end: np.ndarray, horizon: int, spacing: float) -> np.ndarray:
    """(B, horizon, 2): the points k * spacing metres (k = 1..horizon) along each episode's path
    from frame `cur`, linearly interpolated between frames; past the episode's end, its last position."""
    out = np.empty((len(cur), horizon, 2))
    k = np.arange(1, horizon + 1) * spacing
    for b, (c, e) in enumerate(zip(cur, end)):
        arc = ep.arc[c:e] - ep.arc[c]
        xy = ep.poses[c:e, :2]
        # The first frame at or past each target distance; its predecessor is before it.
        j = np.minimum(np.searchsorted(arc, k, side="left"), len(arc) - 1)
        i = np.maximum(j - 1, 0)
        span = arc[j] - arc[i]
        w = np.clip(np.divide(k - arc[i], span, out=np.ones_like(span), where=span > 1e-9), 0.0, 1.0)
        out[b] = xy[i] + w[:, None] * (xy[j] - xy[i])
    return out


def turn_in_place_frames(ep: EpisodeSet, index: np.ndarray, owner: np.ndarray) -> np.ndarray:
    """Positions in `index` of the frames where the expert turns in place (see the module doc)."""
    ahead = np.minimum(index + TURN_LOOKAHEAD, ep.ends[owner] - 1)
    travel = ep.arc[ahead] - ep.arc[index]
    dyaw = np.angle(np.exp(1j * (ep.poses[ahead, 2] - ep.poses[index, 2])))
    return np.flatnonzero((travel < TURN_MAX_TRAVEL_M) & (np.abs(dyaw) > TURN_MIN_YAW_RAD))


class Sampler:
    def __init__(self, episodes: EpisodeSet, cfg: SamplingConfig):
        self.ep, self.cfg = episodes, cfg
        idx, owner = [], []
        for e, (s, t) in enumerate(zip(episodes.starts, episodes.ends)):
            frames = np.arange(s + cfg.context_size, t - 1)  # at least one future frame
            idx.append(frames)
            owner.append(np.full(len(frames), e))
        self.index = np.concatenate(idx)
        self.owner = np.concatenate(owner)
        if len(self.index) == 0:
            raise ValueError("episodes are too short for the context size")
        if not 0.0 <= cfg.turn_share < 1.0:
            raise ValueError(f"turn_share must be in [0, 1), got {cfg.turn_share}")
        self.turn_in_place = turn_in_place_frames(episodes, self.index, self.owner)

    def __len__(self):
        return len(self.index)

    def draw(self, rng: np.random.Generator, size: int) -> np.ndarray:
        """Indices into `self.index`: uniform, with `turn_share` of them replaced by turn frames."""
        pick = rng.integers(0, len(self.index), size)
        if self.cfg.turn_share > 0 and len(self.turn_in_place):
            turn = rng.random(size) < self.cfg.turn_share
            pick[turn] = self.turn_in_place[rng.integers(0, len(self.turn_in_place), int(turn.sum()))]
        return pick

    def batch(self, rng: np.random.Generator, size: int, choice: np.ndarray | None = None):
        cfg, ep = self.cfg, self.ep
        pick = self.draw(rng, size) if choice is None else choice
        cur = self.index[pick]
        own = self.owner[pick]
        start, end = ep.starts[own], ep.ends[own]

        ctx = cur[:, None] + np.arange(-cfg.context_size, 1)[None, :]
        p0 = ep.poses[cur]
        if cfg.waypoints == "path":
            future = positions_along_path(ep, cur, end, cfg.horizon, cfg.metric_spacing_m)
        else:
            fut = np.minimum(cur[:, None] + np.arange(1, cfg.horizon + 1)[None, :], (end - 1)[:, None])
            future = ep.poses[fut][..., :2]
        local = in_robot_frame(p0[:, None], future)
        actions = normalised_deltas(local / cfg.metric_spacing_m, cfg.action_min, cfg.action_max)

        ahead = np.minimum(cfg.max_goal, end - 1 - cur)
        offset = np.floor(rng.random(size) * (ahead + 1)).astype(np.int64)
        goal = cur + offset
        distance = offset.astype(np.float32)
        negative = rng.random(size) < cfg.negative_prob if len(ep) > 1 else np.zeros(size, bool)
        for k in np.flatnonzero(negative):
            other = rng.integers(0, len(ep) - 1)
            other += other >= own[k]
            goal[k] = rng.integers(ep.starts[other], ep.ends[other])
            distance[k] = cfg.max_goal
        goal_mask = rng.random(size) < cfg.goal_mask_prob
        batch = {
            "obs": ep.frames[ctx],  # (B, C+1, H, W, 3) uint8
            "goal": ep.frames[goal],  # (B, H, W, 3)
            "actions": actions.astype(np.float32),
            "distance": distance,
            "goal_mask": goal_mask,
        }
        if cfg.point_goal_prob > 0:
            is_point = ~goal_mask & (rng.random(size) < cfg.point_goal_prob)
            # A point goal is never a negative: it is where this robot went.
            negative &= ~is_point
            to_end = end - 1 - cur
            reach = np.where(rng.random(size) < cfg.point_goal_far_prob, to_end, np.minimum(cfg.max_goal, to_end))
            ahead_steps = 1 + np.floor(rng.random(size) * np.maximum(reach, 1)).astype(np.int64)
            target = np.minimum(cur + ahead_steps, end - 1)
            point = in_robot_frame(p0, ep.poses[target, :2])
            batch["point_goal"] = point.astype(np.float32)
            batch["goal_is_point"] = is_point
        # A hidden goal cannot be wrong, so negatives still teach exploration.
        batch["action_valid"] = ~negative | goal_mask
        return batch


def images_to_tensor(frames: np.ndarray, mean=IMAGENET_MEAN, std=IMAGENET_STD) -> torch.Tensor:
    """(..., H, W, 3) uint8 → (B, 3*k, H, W) float, ImageNet-normalised, frames stacked on channels."""
    x = torch.from_numpy(frames).float().div_(255.0)
    x = (x - torch.tensor(mean)) / torch.tensor(std)
    if x.dim() == 5:  # (B, k, H, W, 3)
        b, k, h, w, _ = x.shape
        return x.permute(0, 1, 4, 2, 3).reshape(b, 3 * k, h, w).contiguous()
    return x.permute(0, 3, 1, 2).contiguous()
