"""Consistency distillation (Song et al. 2023, Algorithm 2) of an EDM teacher into a one-step model.

The consistency function keeps EDM's network and input scaling but uses the boundary-condition
parameterisation ``c_skip = sd^2 / ((s - s_min)^2 + sd^2)``, ``c_out = (s - s_min) sd / sqrt(s^2 + sd^2)``,
so ``f(x, sigma_min) = x`` exactly.
"""

from __future__ import annotations

from collections.abc import Callable

import torch

from . import sampling
from .edm import EDMDenoiser, PreconditionedModel, unwrap


class ConsistencyFunction(PreconditionedModel):
    """``f(x, sigma, rah)`` with the boundary-condition scalings (``f(x, sigma_min) = x``)."""

    kind = "consistency"

    def preconditioning(self, sigma: torch.Tensor):
        sd, smin = self.config.sigma_data, self.config.sigma_min
        c_skip = sd**2 / ((sigma - smin) ** 2 + sd**2)
        c_out = (sigma - smin) * sd / (sigma**2 + sd**2).sqrt()
        c_in = 1.0 / (sigma**2 + sd**2).sqrt()
        c_noise = sigma.log() / 4.0
        return c_skip, c_out, c_in, c_noise


@torch.no_grad()
def heun_teacher_step(
    teacher: EDMDenoiser,
    x: torch.Tensor,
    sigma: torch.Tensor,
    sigma_next: torch.Tensor,
    rah: torch.Tensor,
    denoised_range: tuple[float, float] | None = None,
) -> torch.Tensor:
    """One Heun step of the probability-flow ODE ``dx/ds = (x - D(x, s)) / s`` from ``sigma`` to ``sigma_next`` (> 0).

    With ``denoised_range`` the teacher's estimates ``D`` are clamped to it, as in the sampler.
    """
    view = (-1, 1, 1, 1)
    s, s_next = sigma.reshape(view), sigma_next.reshape(view)
    d = (x - sampling.clamp_denoised(teacher(x, sigma, rah), denoised_range)) / s
    x_euler = x + (s_next - s) * d
    d_next = (x_euler - sampling.clamp_denoised(teacher(x_euler, sigma_next, rah), denoised_range)) / s_next
    return x + (s_next - s) * (0.5 * d + 0.5 * d_next)


def consistency_distillation_loss(
    student: ConsistencyFunction,
    target: ConsistencyFunction,
    teacher: EDMDenoiser,
    bev: torch.Tensor,
    rah: torch.Tensor,
    generator: torch.Generator,
    num_scales: int = 40,
    distance: Callable | None = None,
    rank_slice: slice = slice(None),
    clamp_teacher: bool = True,
    occupied_weight: float = 1.0,
) -> tuple[torch.Tensor, dict]:
    """``d(f_theta(x_{n+1}, s_{n+1}), f_target(x_hat_n, s_n))`` with ``x_hat_n`` one teacher Heun step back.

    ``n`` is uniform on 1..N-1 over the ascending Karras grid of ``num_scales`` levels; ``distance``
    maps two model-scale batches to per-sample distances (default: mean squared error, "L2").
    ``clamp_teacher``: the teacher's denoised estimates are clamped to the data range in that step.
    ``occupied_weight`` multiplies the L2 distance on the pixels the training target ``bev`` occupies,
    so that the student pays more for losing the teacher's thin, sparse obstacles than for free space.
    """
    cfg = unwrap(student).config
    sigmas = torch.as_tensor(
        sampling.consistency_discretisation(num_scales, cfg.sigma_min, cfg.sigma_max, cfg.rho), dtype=torch.float32
    )
    factor = 1 if rank_slice.step is None else rank_slice.step
    global_shape = (bev.shape[0] * factor,) + tuple(bev.shape[1:])
    n = torch.randint(0, num_scales - 1, (global_shape[0],), generator=generator)[rank_slice]
    noise = torch.randn(global_shape, generator=generator)[rank_slice].to(bev.device)
    sigma_next, sigma = sigmas[n + 1].to(bev.device), sigmas[n].to(bev.device)
    x_next = bev + sigma_next.reshape(-1, 1, 1, 1) * noise
    x_hat = heun_teacher_step(
        teacher, x_next, sigma_next, sigma, rah, sampling.DENOISED_RANGE if clamp_teacher else None
    )
    with torch.no_grad():
        target_out = target(x_hat, sigma, rah)
    out = student(x_next, sigma_next, rah)
    if distance is None:
        squared_error = (out - target_out) ** 2
        if occupied_weight != 1.0:
            squared_error = squared_error * torch.where(bev > 0, occupied_weight, 1.0)
        per_sample = squared_error.mean(dim=(1, 2, 3))
    elif occupied_weight != 1.0:
        raise ValueError("occupied_weight weighs the L2 distance's pixels; an LPIPS distance has none")
    else:
        per_sample = distance(out, target_out).reshape(-1)
    loss = per_sample.mean()
    return loss, {"distance": loss.detach()}


@torch.no_grad()
def consistency_sample_torch(
    model: ConsistencyFunction, rah: torch.Tensor, num_steps: int = 1, generator: torch.Generator | None = None
) -> torch.Tensor:
    """One-step (or multistep, re-noising) sampling from ``x_T ~ N(0, sigma_max^2)``; model-scale BEV."""
    cfg = model.config
    shape = (rah.shape[0], 1) + tuple(rah.shape[2:])
    x = torch.randn(shape, generator=generator).to(rah.device) * cfg.sigma_max
    return sampling.consistency_sample(
        lambda y, s: model(y, s, rah),
        x,
        num_steps,
        lambda: torch.randn(shape, generator=generator).to(rah.device),
        cfg.sigma_min,
        cfg.sigma_max,
        cfg.rho,
    )
