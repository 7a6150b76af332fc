"""The forward (noising) half of NoMaD's DDPM: 10 steps, squaredcos_cap_v2 betas capped at 0.999.
The reverse loop runs in Rust (navid_core::ddpm), checked against diffusers."""
import math

import torch


class NoiseSchedule:
    def __init__(self, steps: int = 10, max_beta: float = 0.999):
        def abar(t):
            return math.cos((t + 0.008) / 1.008 * math.pi / 2) ** 2

        betas = [min(1 - abar((i + 1) / steps) / abar(i / steps), max_beta) for i in range(steps)]
        self.steps = steps
        self.betas = torch.tensor(betas, dtype=torch.float32)
        self.alphas_cumprod = torch.cumprod(1.0 - self.betas, dim=0)

    def add_noise(self, x0: torch.Tensor, noise: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        ac = self.alphas_cumprod[t].view(-1, *([1] * (x0.dim() - 1)))
        return ac.sqrt() * x0 + (1 - ac).sqrt() * noise
