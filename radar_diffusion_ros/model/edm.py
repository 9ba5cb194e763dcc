"""EDM (Karras et al. 2022): preconditioned denoiser, training loss and Heun sampler, conditioned on the RAH.

Images enter the model in [-1, 1]: ``bev_model = 2 bev - 1`` and ``rah_model = 2 rah - 1``
(``sampling.BEV_NORMALIZATION`` / ``RAH_NORMALIZATION``, recorded in the exported metadata).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import torch
from torch import nn

from . import sampling
from .unet import UNet


@dataclass(frozen=True)
class DiffusionConfig:
    sigma_min: float = sampling.SIGMA_MIN
    sigma_max: float = sampling.SIGMA_MAX
    sigma_data: float = sampling.SIGMA_DATA
    rho: float = sampling.RHO
    p_mean: float = -1.2
    p_std: float = 1.2

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, values: dict) -> DiffusionConfig:
        return cls(**{k: float(v) for k, v in values.items()})


def bev_to_model(bev: torch.Tensor) -> torch.Tensor:
    n = sampling.BEV_NORMALIZATION
    return bev * n["scale"] + n["offset"]


def model_to_bev(x: torch.Tensor) -> torch.Tensor:
    n = sampling.BEV_NORMALIZATION
    return ((x - n["offset"]) / n["scale"]).clamp(0.0, 1.0)


def rah_to_model(rah: torch.Tensor) -> torch.Tensor:
    n = sampling.RAH_NORMALIZATION
    return rah * n["scale"] + n["offset"]


def unwrap(module: nn.Module) -> nn.Module:
    """The module inside torch.compile and DistributedDataParallel wrappers (or the module itself)."""
    module = getattr(module, "_orig_mod", module)
    module = getattr(module, "module", module)
    return getattr(module, "_orig_mod", module)


def _as_batch(sigma, x: torch.Tensor) -> torch.Tensor:
    sigma = torch.as_tensor(sigma, dtype=x.dtype, device=x.device)
    return sigma.expand(x.shape[0]) if sigma.ndim == 0 else sigma.reshape(x.shape[0])


class PreconditionedModel(nn.Module):
    """``c_skip(sigma) x + c_out(sigma) F(c_in(sigma) x ++ rah, c_noise(sigma))`` around the U-Net ``F``.

    Subclasses choose the scalings (``preconditioning``); the forward pass is the same for the EDM
    denoiser and the consistency function.
    """

    kind = ""

    def __init__(self, net: UNet, config: DiffusionConfig | None = None):
        super().__init__()
        self.net = net
        self.config = config or DiffusionConfig()

    def preconditioning(self, sigma: torch.Tensor):
        raise NotImplementedError

    def forward(self, x: torch.Tensor, sigma, rah: torch.Tensor) -> torch.Tensor:
        sigma = _as_batch(sigma, x)
        c_skip, c_out, c_in, c_noise = self.preconditioning(sigma)
        view = (-1, 1, 1, 1)
        f = self.net(torch.cat([c_in.reshape(view) * x, rah], dim=1), c_noise)
        return c_skip.reshape(view) * x + c_out.reshape(view) * f


class EDMDenoiser(PreconditionedModel):
    """``D(x, sigma, rah)`` with EDM's scalings (Table 1, "Ours")."""

    kind = "edm"

    def preconditioning(self, sigma: torch.Tensor):
        sd = self.config.sigma_data
        c_skip = sd**2 / (sigma**2 + sd**2)
        c_out = sigma * sd / (sigma**2 + sd**2).sqrt()
        c_in = 1.0 / (sigma**2 + sd**2).sqrt()
        c_noise = sigma.log() / 4.0
        return c_skip, c_out, c_in, c_noise


def edm_loss(
    denoiser: EDMDenoiser,
    bev: torch.Tensor,
    rah: torch.Tensor,
    generator: torch.Generator,
    perceptual: Callable | None = None,
    mse_weight: float = 0.8,
    perceptual_weight: float = 0.2,
    rank_slice: slice = slice(None),
    occupied_weight: float = 1.0,
) -> tuple[torch.Tensor, dict]:
    """EDM training loss on model-scale ``bev`` [B, 1, H, W] and ``rah`` [B, history, H, W].

    Sigmas are log-normal (P_mean, P_std); the MSE carries EDM's weight
    ``lambda = (sigma^2 + sd^2) / (sigma sd)^2``. With ``perceptual`` (LPIPS) the loss is
    ``mse_weight * MSE + perceptual_weight * LPIPS(D, bev)``, else the weighted MSE alone.
    ``occupied_weight`` multiplies the squared error of the target's occupied pixels (``bev > 0``): the
    BEV is mostly free space, and a plain MSE lets thin, sparse obstacles (poles, trunks) go unpredicted.
    Noise is drawn for the global batch from ``generator`` and ``rank_slice`` picks this process's
    samples, so data-parallel runs see the same noise as a single process. ``parts`` are detached
    tensors (no device synchronisation); the caller turns them into numbers when it logs.
    """
    cfg = unwrap(denoiser).config
    global_shape = (bev.shape[0] * _slice_factor(rank_slice),) + tuple(bev.shape[1:])
    sigma = (torch.randn(global_shape[0], generator=generator) * cfg.p_std + cfg.p_mean).exp()[rank_slice]
    noise = torch.randn(global_shape, generator=generator)[rank_slice]
    sigma, noise = sigma.to(bev.device), noise.to(bev.device)
    denoised = denoiser(bev + sigma.reshape(-1, 1, 1, 1) * noise, sigma, rah)
    weight = (sigma**2 + cfg.sigma_data**2) / (sigma * cfg.sigma_data) ** 2
    squared_error = (denoised - bev) ** 2
    if occupied_weight != 1.0:
        squared_error = squared_error * torch.where(bev > 0, occupied_weight, 1.0)
    mse = (weight * squared_error.mean(dim=(1, 2, 3))).mean()
    parts = {"mse": mse.detach()}
    if perceptual is None:
        return mse, parts
    lp = perceptual(denoised, bev).mean()
    parts["lpips"] = lp.detach()
    return mse_weight * mse + perceptual_weight * lp, parts


def _slice_factor(rank_slice: slice) -> int:
    return 1 if rank_slice.step is None else rank_slice.step


@torch.no_grad()
def edm_sample(
    denoiser: EDMDenoiser,
    rah: torch.Tensor,
    num_steps: int = 40,
    generator: torch.Generator | None = None,
    clamp: bool = True,
) -> torch.Tensor:
    """Heun sampling (EDM Algorithm 1, deterministic) conditioned on model-scale ``rah``; model-scale BEV.

    ``clamp``: every denoised estimate clipped to the data range (``sampling.DENOISED_RANGE``).
    """
    cfg = denoiser.config
    shape = (rah.shape[0], 1) + tuple(rah.shape[2:])
    x = torch.randn(shape, generator=generator).to(rah.device) * cfg.sigma_max
    return sampling.heun_sample(
        lambda y, s: denoiser(y, s, rah),
        x,
        num_steps,
        cfg.sigma_min,
        cfg.sigma_max,
        cfg.rho,
        sampling.DENOISED_RANGE if clamp else None,
    )
