"""Noise schedule and samplers, separate from the network (as in diffusers).

One `CosineSchedule` (Nichol & Dhariwal 2021, InterDiff's choice) serves
training (q_sample) and both samplers. The network predicts x0; a sampler
turns x0 estimates into the next, less noisy sample. `denoise_fn(x_t, t)`
must return the x0 estimate with the known past already in-painted, so every
step, and the final output, keep the past exact.
"""

from __future__ import annotations

import math
from typing import Callable

import torch

Denoiser = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
Noise = Callable[[tuple], torch.Tensor]  # shape -> standard normal noise


def gaussian(generator: torch.Generator | None = None, device="cpu") -> Noise:
    return lambda shape: torch.randn(shape, generator=generator, device=device)


class CosineSchedule:
    def __init__(self, steps: int = 1000, s: float = 0.008, max_beta: float = 0.999):
        t = torch.arange(steps + 1, dtype=torch.float64) / steps
        f = torch.cos((t + s) / (1 + s) * math.pi / 2) ** 2
        alpha_bar = f / f[0]
        betas = (1 - alpha_bar[1:] / alpha_bar[:-1]).clamp(max=max_beta)
        self.steps = steps
        self.betas = betas
        self.alphas_cumprod = torch.cumprod(1 - betas, dim=0)  # alpha_bar_t for t = 0..steps-1
        # the samplers' coefficients as Python numbers, and the DDIM steps of each count once worked out:
        # an export of the sampler (coopdiff_core.model.onnx_network) traces neither
        self._alpha_bar = self.alphas_cumprod.tolist()
        self._ddim_timesteps: dict[int, list[int]] = {}

    def _at(self, values: torch.Tensor, t: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
        out = values.to(like.device)[t].to(like.dtype)
        return out.reshape(-1, *([1] * (like.dim() - 1)))

    def q_sample(self, x0: torch.Tensor, t: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """Noisy x_t from clean x0 at integer steps t (B,)."""
        ab = self._at(self.alphas_cumprod, t, x0)
        return ab.sqrt() * x0 + (1 - ab).sqrt() * noise

    def ddpm_sample(self, denoise_fn: Denoiser, shape, noise: Noise | None = None, device="cpu") -> torch.Tensor:
        """Ancestral sampling over every training step (the posterior q(x_{t-1} | x_t, x0))."""
        noise = noise or gaussian(device=device)
        x = noise(shape)
        ac = self.alphas_cumprod
        for step in range(self.steps - 1, -1, -1):
            t = torch.full((shape[0],), step, dtype=torch.long, device=device)
            x0 = denoise_fn(x, t)
            if step == 0:
                return x0
            ab, ab_prev, beta = ac[step], ac[step - 1], self.betas[step]
            coef_x0 = (ab_prev.sqrt() * beta / (1 - ab)).item()
            coef_xt = ((1 - beta).sqrt() * (1 - ab_prev) / (1 - ab)).item()
            var = (beta * (1 - ab_prev) / (1 - ab)).item()
            x = coef_x0 * x0 + coef_xt * x + math.sqrt(var) * noise(shape)
        return x

    def ddim_timesteps(self, num_steps: int) -> list[int]:
        if not 1 <= num_steps <= self.steps:
            raise ValueError(f"DDIM steps must be in 1..{self.steps}, got {num_steps}")
        if num_steps not in self._ddim_timesteps:
            self._ddim_timesteps[num_steps] = (torch.linspace(self.steps - 1, 0, num_steps).round().long()
                                               .unique_consecutive().tolist())
        return list(self._ddim_timesteps[num_steps])

    def ddim_sample(self, denoise_fn: Denoiser, shape, num_steps: int = 10, eta: float = 0.0,
                    noise: Noise | None = None, device="cpu") -> torch.Tensor:
        """DDIM (Song et al. 2021) over `num_steps` of the training steps; eta = 0 is deterministic given the noise."""
        noise = noise or gaussian(device=device)
        x = noise(shape)
        ac = self._alpha_bar
        steps = self.ddim_timesteps(num_steps)
        for i, step in enumerate(steps):
            t = torch.full((shape[0],), step, dtype=torch.long, device=device)
            x0 = denoise_fn(x, t)
            if i == len(steps) - 1:
                return x0
            ab, ab_prev = ac[step], ac[steps[i + 1]]
            eps = (x - math.sqrt(ab) * x0) / math.sqrt(1 - ab)
            sigma = eta * math.sqrt((1 - ab_prev) / (1 - ab) * (1 - ab / ab_prev))
            x = math.sqrt(ab_prev) * x0 + math.sqrt(max(1 - ab_prev - sigma ** 2, 0.0)) * eps
            if sigma > 0:
                x = x + sigma * noise(shape)
        return x
