"""ConditionalUnet1D, the noise-prediction network of NoMaD, in the diffusion_policy layout
(module and parameter names match, so NoMaD checkpoints and navid's candle port share them).
FiLM conditioning is bias-only (cond_predict_scale=False), as NoMaD uses it."""
import math

import torch
from torch import nn


class SinusoidalPosEmb(nn.Module):
    def __init__(self, dim: int):
        super().__init__()
        self.dim = dim

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        half = self.dim // 2
        scale = math.log(10000) / (half - 1)
        freqs = torch.exp(torch.arange(half, device=x.device, dtype=torch.float32) * -scale)
        emb = x.float()[:, None] * freqs[None, :]
        return torch.cat((emb.sin(), emb.cos()), dim=-1)


class Conv1dBlock(nn.Module):
    """Conv1d -> GroupNorm -> Mish."""

    def __init__(self, inp: int, out: int, kernel: int, groups: int = 8):
        super().__init__()
        self.block = nn.Sequential(nn.Conv1d(inp, out, kernel, padding=kernel // 2), nn.GroupNorm(groups, out), nn.Mish())

    def forward(self, x):
        return self.block(x)


class Downsample1d(nn.Module):
    def __init__(self, dim: int):
        super().__init__()
        self.conv = nn.Conv1d(dim, dim, 3, 2, 1)

    def forward(self, x):
        return self.conv(x)


class Upsample1d(nn.Module):
    def __init__(self, dim: int):
        super().__init__()
        self.conv = nn.ConvTranspose1d(dim, dim, 4, 2, 1)

    def forward(self, x):
        return self.conv(x)


class ConditionalResidualBlock1D(nn.Module):
    def __init__(self, inp: int, out: int, cond_dim: int, kernel: int = 3, groups: int = 8):
        super().__init__()
        self.blocks = nn.ModuleList([Conv1dBlock(inp, out, kernel, groups), Conv1dBlock(out, out, kernel, groups)])
        # Index 1 is the Linear, as in diffusion_policy (Mish, Linear, Rearrange).
        self.cond_encoder = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, out), nn.Unflatten(-1, (out, 1)))
        self.residual_conv = nn.Conv1d(inp, out, 1) if inp != out else nn.Identity()

    def forward(self, x, cond):
        h = self.blocks[0](x) + self.cond_encoder(cond)
        h = self.blocks[1](h)
        return h + self.residual_conv(x)


class ConditionalUnet1D(nn.Module):
    def __init__(self, input_dim: int, global_cond_dim: int, diffusion_step_embed_dim: int = 256,
                 down_dims=(64, 128, 256), kernel_size: int = 3, n_groups: int = 8):
        super().__init__()
        dims = [input_dim, *down_dims]
        dsed = diffusion_step_embed_dim
        self.diffusion_step_encoder = nn.Sequential(
            SinusoidalPosEmb(dsed), nn.Linear(dsed, dsed * 4), nn.Mish(), nn.Linear(dsed * 4, dsed)
        )
        cond_dim = dsed + global_cond_dim
        in_out = list(zip(dims[:-1], dims[1:]))
        mid = dims[-1]
        crb = lambda a, b: ConditionalResidualBlock1D(a, b, cond_dim, kernel_size, n_groups)
        self.mid_modules = nn.ModuleList([crb(mid, mid), crb(mid, mid)])
        self.down_modules = nn.ModuleList()
        for i, (a, b) in enumerate(in_out):
            last = i >= len(in_out) - 1
            self.down_modules.append(nn.ModuleList([crb(a, b), crb(b, b), nn.Identity() if last else Downsample1d(b)]))
        self.up_modules = nn.ModuleList()
        for i, (a, b) in enumerate(reversed(in_out[1:])):
            last = i >= len(in_out) - 1
            self.up_modules.append(
                nn.ModuleList([crb(b * 2, a), crb(a, a), nn.Identity() if last else Upsample1d(a)])
            )
        start = down_dims[0]
        self.final_conv = nn.Sequential(Conv1dBlock(start, start, kernel_size, n_groups), nn.Conv1d(start, input_dim, 1))

    def forward(self, sample, timestep, global_cond):
        """sample (B, T, input_dim), timestep (B,) or scalar, global_cond (B, global_cond_dim)."""
        x = sample.moveaxis(-1, -2)
        t = torch.as_tensor(timestep, device=sample.device)
        if t.ndim == 0:
            t = t[None]
        t = t.expand(sample.shape[0])
        cond = torch.cat([self.diffusion_step_encoder(t), global_cond], dim=-1)
        skips = []
        for res1, res2, down in self.down_modules:
            x = res2(res1(x, cond), cond)
            skips.append(x)
            x = down(x)
        for m in self.mid_modules:
            x = m(x, cond)
        for res1, res2, up in self.up_modules:
            x = torch.cat((x, skips.pop()), dim=1)
            x = res2(res1(x, cond), cond)
            x = up(x)
        return self.final_conv(x).moveaxis(-1, -2)
