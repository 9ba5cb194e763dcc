"""Noise schedules and samplers shared by torch code and the onnxruntime runner (numpy only).

The samplers are written with plain arithmetic, so they work on numpy arrays and torch tensors
alike; ``denoise(x, sigma)`` / ``consistency(x, sigma)`` get the batch and a float sigma.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

SIGMA_MIN = 0.002
SIGMA_MAX = 80.0
SIGMA_DATA = 0.5
RHO = 7.0

# Model-side scaling of the images: model value = scale * value_in_[0, 1] + offset.
BEV_NORMALIZATION = {"scale": 2.0, "offset": -1.0, "range": [0.0, 1.0]}
RAH_NORMALIZATION = {"scale": 2.0, "offset": -1.0, "range": [0.0, 1.0]}
DEFAULT_THRESHOLD = 64.0 / 255.0
# The data range in model scale: a denoised estimate outside it is error only (the posterior mean of
# data in [-1, 1] lies in [-1, 1]), so the samplers clamp it there at every step, as the reference does.
DENOISED_RANGE = (BEV_NORMALIZATION["offset"], BEV_NORMALIZATION["offset"] + BEV_NORMALIZATION["scale"])


def clamp_denoised(denoised, denoised_range: tuple[float, float] | None = DENOISED_RANGE):
    """``denoised`` clipped to ``denoised_range`` (numpy array or torch tensor); ``None``: unchanged."""
    return denoised if denoised_range is None else denoised.clip(*denoised_range)


def karras_sigmas(num: int, sigma_min: float = SIGMA_MIN, sigma_max: float = SIGMA_MAX, rho: float = RHO) -> np.ndarray:
    """``num`` noise levels from ``sigma_max`` down to ``sigma_min`` (Karras et al. 2022, eq. 5), float64."""
    if num < 1:
        raise ValueError(f"need at least one noise level, got {num}")
    if num == 1:
        return np.array([sigma_max], dtype=np.float64)
    ramp = np.arange(num, dtype=np.float64) / (num - 1)
    inv_max, inv_min = sigma_max ** (1.0 / rho), sigma_min ** (1.0 / rho)
    sigmas = (inv_max + ramp * (inv_min - inv_max)) ** rho
    sigmas[0], sigmas[-1] = sigma_max, sigma_min
    return sigmas


def consistency_discretisation(
    num: int, sigma_min: float = SIGMA_MIN, sigma_max: float = SIGMA_MAX, rho: float = RHO
) -> np.ndarray:
    """The ascending grid ``sigma_1 = sigma_min < ... < sigma_N = sigma_max`` of consistency distillation."""
    if num < 2:
        raise ValueError(f"consistency distillation needs N >= 2 noise levels, got {num}")
    return karras_sigmas(num, sigma_min, sigma_max, rho)[::-1].copy()


def heun_sample(
    denoise: Callable,
    x,
    num_steps: int,
    sigma_min=SIGMA_MIN,
    sigma_max=SIGMA_MAX,
    rho=RHO,
    denoised_range: tuple[float, float] | None = DENOISED_RANGE,
):
    """EDM Algorithm 1, deterministic (S_churn = 0): ``num_steps`` Heun steps, ``2 num_steps - 1`` evaluations.

    ``x`` is the initial noise already scaled by ``sigma_max``; returns the sample at sigma = 0.
    Every denoised estimate is clamped to ``denoised_range`` (``None``: the plain ODE).
    """
    sigmas = [float(s) for s in karras_sigmas(num_steps, sigma_min, sigma_max, rho)] + [0.0]
    for i in range(num_steps):
        t, t_next = sigmas[i], sigmas[i + 1]
        d = (x - clamp_denoised(denoise(x, t), denoised_range)) / t
        x_next = x + (t_next - t) * d
        if t_next > 0:
            d_next = (x_next - clamp_denoised(denoise(x_next, t_next), denoised_range)) / t_next
            x_next = x + (t_next - t) * (0.5 * d + 0.5 * d_next)
        x = x_next
    return x


def multistep_sigmas(num_steps: int, sigma_min=SIGMA_MIN, sigma_max=SIGMA_MAX, rho=RHO) -> np.ndarray:
    """Noise levels of multistep consistency sampling: ``sigma_max`` then the Karras grid above ``sigma_min``."""
    return karras_sigmas(num_steps + 1, sigma_min, sigma_max, rho)[:num_steps]


def consistency_sample(
    consistency: Callable,
    x,
    num_steps: int,
    noise: Callable,
    sigma_min=SIGMA_MIN,
    sigma_max=SIGMA_MAX,
    rho=RHO,
    denoised_range: tuple[float, float] | None = DENOISED_RANGE,
):
    """Consistency-model sampling (Song et al. 2023, Algorithm 1).

    ``x`` is the initial noise scaled by ``sigma_max``; one step is ``f(x, sigma_max)``. Each further
    step re-noises the estimate to the next level tau with ``sqrt(tau^2 - sigma_min^2) * noise()``.
    Every estimate is clamped to ``denoised_range`` (before it is re-noised), as in the Heun sampler.
    """
    sigmas = multistep_sigmas(num_steps, sigma_min, sigma_max, rho)
    out = clamp_denoised(consistency(x, float(sigmas[0])), denoised_range)
    for tau in sigmas[1:]:
        out = clamp_denoised(
            consistency(out + float(np.sqrt(tau**2 - sigma_min**2)) * noise(), float(tau)), denoised_range
        )
    return out
