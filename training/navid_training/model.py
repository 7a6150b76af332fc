"""navid's policy network in NoMaD's layout: `vision_encoder` (image encoders, token
compression, the context transformer), `noise_pred_net` (ConditionalUnet1D) and
`dist_pred_net`. The default image encoder is a compact CNN; NoMaD's EfficientNet-B0 comes with
checkpoint conversion. With `point_goal_hidden` the goal token can instead come from a point goal
(its position in base_link) through a small MLP, as NoMaD-P / ViNT-P take point goals."""
import torch
from torch import nn

from .context import ContextTransformer, DenseNetwork
from .efficientnet import EfficientNetB0
from .unet1d import ConditionalUnet1D


class SmallCnnEncoder(nn.Module):
    """Stride-2 3x3 convolutions with GroupNorm and SiLU, then a global average: (B, C, H, W) -> (B, F)."""

    def __init__(self, in_channels: int, widths=(32, 64, 128, 256), groups: int = 8):
        super().__init__()
        layers, c = [], in_channels
        for w in widths:
            layers += [nn.Conv2d(c, w, 3, stride=2, padding=1), nn.GroupNorm(groups, w), nn.SiLU()]
            c = w
        self.layers = nn.Sequential(*layers)
        self.out_features = c

    def forward(self, x):
        return self.layers(x).mean(dim=(2, 3))


# Point goals farther than this read as this far: beyond it only the direction matters.
POINT_GOAL_RANGE_M = 10.0


def point_goal_features(goal_xy: torch.Tensor, range_m: float = POINT_GOAL_RANGE_M) -> torch.Tensor:
    """(B, 2) metres in base_link -> (B, 3): cos and sin of the bearing, distance / range capped at 1.
    crates/navid_model/src/policy.rs computes the same."""
    distance = torch.linalg.norm(goal_xy, dim=-1, keepdim=True)
    bearing = torch.atan2(goal_xy[:, 1:2], goal_xy[:, 0:1])
    return torch.cat([torch.cos(bearing), torch.sin(bearing), distance.clamp(max=range_m) / range_m], dim=-1)


class PointGoalEncoder(nn.Module):
    """Point-goal features (B, 3) -> a goal token (B, D)."""

    def __init__(self, d_model: int, hidden: int, range_m: float = POINT_GOAL_RANGE_M):
        super().__init__()
        self.range_m = range_m
        self.network = nn.Sequential(nn.Linear(3, hidden), nn.SiLU(), nn.Linear(hidden, hidden), nn.SiLU(),
                                     nn.Linear(hidden, d_model))

    def forward(self, goal_xy):
        return self.network(point_goal_features(goal_xy, self.range_m))


class VisionEncoder(ContextTransformer):
    """obs (B, 3*(context+1), H, W), oldest frame first; goal (B, 3, H, W); goal_mask (B,);
    with a point-goal encoder also point_goal (B, 2) metres and goal_is_point (B,): where set, the
    goal token is the point goal's instead of the image's."""

    def __init__(self, d_model: int, context_size: int, heads: int, layers: int, ff_factor: int = 4,
                 widths=(32, 64, 128, 256), groups: int = 8, encoder: str = "small_cnn", point_goal_hidden: int = 0):
        super().__init__(d_model, context_size, heads, layers, ff_factor)
        if encoder == "efficientnet_b0":
            self.obs_encoder, self.goal_encoder = EfficientNetB0(3), EfficientNetB0(6)
        elif encoder == "small_cnn":
            self.obs_encoder = SmallCnnEncoder(3, widths, groups)
            self.goal_encoder = SmallCnnEncoder(6, widths, groups)
        else:
            raise ValueError(f"unknown encoder {encoder!r}")
        self.compress_obs_enc = nn.Linear(self.obs_encoder.out_features, d_model)
        self.compress_goal_enc = nn.Linear(self.goal_encoder.out_features, d_model)
        if point_goal_hidden:
            self.point_goal_encoder = PointGoalEncoder(d_model, point_goal_hidden)

    def forward(self, obs, goal, goal_mask, point_goal=None, goal_is_point=None):
        b = obs.shape[0]
        newest_and_goal = torch.cat([obs[:, 3 * self.context_size:], goal], dim=1)
        goal_tok = self.compress_goal_enc(self.goal_encoder(newest_and_goal)).unsqueeze(1)
        if point_goal is not None:
            point_tok = self.point_goal_encoder(point_goal).unsqueeze(1)
            goal_tok = torch.where(goal_is_point[:, None, None], point_tok, goal_tok)
        frames = torch.cat(torch.split(obs, 3, dim=1), dim=0)  # frame-major, as NoMaD
        obs_tok = self.compress_obs_enc(self.obs_encoder(frames))
        obs_tok = obs_tok.reshape(self.context_size + 1, b, -1).transpose(0, 1)
        return super().forward(torch.cat([obs_tok, goal_tok], dim=1), goal_mask)


class Policy(nn.Module):
    def __init__(self, d_model=256, context_size=3, heads=4, layers=4, ff_factor=4, widths=(32, 64, 128, 256),
                 step_embed=256, down_dims=(64, 128, 256), kernel_size=3, groups=8, encoder="small_cnn",
                 point_goal_hidden=0):
        super().__init__()
        self.vision_encoder = VisionEncoder(d_model, context_size, heads, layers, ff_factor, widths, groups, encoder,
                                            point_goal_hidden)
        self.noise_pred_net = ConditionalUnet1D(2, d_model, step_embed, down_dims, kernel_size, groups)
        self.dist_pred_net = DenseNetwork(d_model)

    def forward(self, obs, goal, goal_mask, noisy_actions, timesteps, point_goal=None, goal_is_point=None):
        """The training pass in one call (so DistributedDataParallel sees it): the predicted
        temporal distance (B,) and the predicted noise (B, T, 2)."""
        condition = self.vision_encoder(obs, goal, goal_mask, point_goal, goal_is_point)
        return self.dist_pred_net(condition).squeeze(-1), self.noise_pred_net(noisy_actions, timesteps, condition)
