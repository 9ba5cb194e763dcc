"""ADM-style U-Net (Dhariwal & Nichol 2021) that maps a noisy BEV plus its RAH condition to a BEV.

The network ``F(x_in, c_noise)`` is the raw function inside the EDM / consistency
preconditioning (see ``edm.py`` and ``consistency.py``): its input is the scaled noisy BEV
concatenated with the RAH channels (``history_frames`` of them, oldest first), its noise input
``c_noise = ln(sigma) / 4`` goes through a sinusoidal embedding and an MLP into every residual
block, where it modulates the group norm (scale-shift norm).

Presets:

* ``paper``: the paper's network (128 x 128, 64 channels, multipliers (1, 1, 2, 3, 4), 3 residual
  blocks per level, multi-head attention at 32, 16 and 8 pixels, residual up/down-sampling), about
  34 M parameters.
* ``small``: sized for one-step inference in ~20-30 ms on two CPU threads with onnxruntime; a
  2 x 2 space-to-depth stem runs the network at 64 x 64, 32 channels, multipliers (1, 2, 2, 4),
  one residual block per level, attention only at the lowest resolution (8 x 8); about 3.3 M
  parameters.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import torch
from torch import nn
from torch.nn import functional as F


class UNetConfigError(ValueError):
    """A U-Net configuration that cannot be built."""


@dataclass(frozen=True)
class UNetConfig:
    image_size: int = 128
    history_frames: int = 1
    out_channels: int = 1
    model_channels: int = 64
    channel_mult: tuple[int, ...] = (1, 1, 2, 3, 4)
    num_res_blocks: int = 3
    attention_resolutions: tuple[int, ...] = (32, 16, 8)
    num_head_channels: int = 64
    dropout: float = 0.0
    use_scale_shift_norm: bool = True
    resblock_updown: bool = True
    norm_groups: int = 32
    # Space-to-depth factor of the stem: the U-Net runs at image_size / patch_size.
    patch_size: int = 1
    # Positions fed to the sinusoidal embedding are embedding_scale * c_noise.
    embedding_scale: float = 1000.0
    preset: str = "custom"

    def __post_init__(self) -> None:
        if self.history_frames < 1:
            raise UNetConfigError(f"history_frames must be >= 1, got {self.history_frames}")
        if self.model_channels < 1 or not self.channel_mult or self.num_res_blocks < 1:
            raise UNetConfigError("model_channels, channel_mult and num_res_blocks must be positive")
        if self.patch_size < 1 or self.image_size % self.patch_size:
            raise UNetConfigError(f"image_size {self.image_size} is not a multiple of patch_size {self.patch_size}")
        inner = self.image_size // self.patch_size
        if inner % (2 ** (len(self.channel_mult) - 1)):
            raise UNetConfigError(
                f"image_size / patch_size = {inner} cannot be halved {len(self.channel_mult) - 1} times"
            )

    @property
    def in_channels(self) -> int:
        """Noisy BEV (1 channel) plus the RAH history."""
        return 1 + self.history_frames

    def to_dict(self) -> dict:
        values = asdict(self)
        values["channel_mult"] = list(self.channel_mult)
        values["attention_resolutions"] = list(self.attention_resolutions)
        return values

    @classmethod
    def from_dict(cls, values: dict) -> UNetConfig:
        names = {f.name for f in fields(cls)}
        unknown = set(values) - names
        if unknown:
            raise UNetConfigError(f"unknown U-Net settings {sorted(unknown)}")
        values = dict(values)
        for key in ("channel_mult", "attention_resolutions"):
            if key in values:
                values[key] = tuple(int(v) for v in values[key])
        return cls(**values)


PRESETS: dict[str, UNetConfig] = {
    "paper": UNetConfig(preset="paper"),
    "small": UNetConfig(
        model_channels=32,
        channel_mult=(1, 2, 2, 4),
        num_res_blocks=1,
        attention_resolutions=(8,),
        num_head_channels=32,
        resblock_updown=False,
        norm_groups=8,
        patch_size=2,
        preset="small",
    ),
}


def preset_config(name: str, history_frames: int = 1, **overrides) -> UNetConfig:
    if name not in PRESETS:
        raise UNetConfigError(f"unknown preset {name!r}; choose one of {sorted(PRESETS)}")
    values = PRESETS[name].to_dict()
    values.update(history_frames=history_frames, **overrides)
    return UNetConfig.from_dict(values)


def count_parameters(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


def _norm(channels: int, groups: int) -> nn.GroupNorm:
    return nn.GroupNorm(math.gcd(groups, channels), channels, eps=1e-6)


def _zero(module: nn.Module) -> nn.Module:
    for p in module.parameters():
        nn.init.zeros_(p)
    return module


def sinusoidal_embedding(positions: torch.Tensor, dim: int, max_period: float = 10000.0) -> torch.Tensor:
    """``[B] -> [B, dim]`` cos/sin features at geometrically spaced frequencies (ADM's timestep embedding)."""
    half = dim // 2
    freqs = torch.exp(-math.log(max_period) * torch.arange(half, dtype=torch.float32, device=positions.device) / half)
    args = positions.float()[:, None] * freqs[None]
    emb = torch.cat([torch.cos(args), torch.sin(args)], dim=-1)
    if dim % 2:
        emb = torch.cat([emb, torch.zeros_like(emb[:, :1])], dim=-1)
    return emb


class ResBlock(nn.Module):
    def __init__(self, channels, emb_channels, out_channels, dropout, scale_shift, groups, resample=None):
        super().__init__()
        self.scale_shift = scale_shift
        self.resample = resample
        self.in_norm = _norm(channels, groups)
        self.in_conv = nn.Conv2d(channels, out_channels, 3, padding=1)
        self.emb = nn.Linear(emb_channels, 2 * out_channels if scale_shift else out_channels)
        self.out_norm = _norm(out_channels, groups)
        self.dropout = nn.Dropout(dropout)
        self.out_conv = _zero(nn.Conv2d(out_channels, out_channels, 3, padding=1))
        self.skip = nn.Identity() if channels == out_channels else nn.Conv2d(channels, out_channels, 1)

    def _resample(self, x: torch.Tensor) -> torch.Tensor:
        if self.resample == "down":
            return F.avg_pool2d(x, 2)
        if self.resample == "up":
            return F.interpolate(x, scale_factor=2.0, mode="nearest")
        return x

    def forward(self, x: torch.Tensor, emb: torch.Tensor) -> torch.Tensor:
        h = F.silu(self.in_norm(x))
        h = self.in_conv(self._resample(h))
        x = self._resample(x)
        e = self.emb(F.silu(emb))[:, :, None, None]
        if self.scale_shift:
            scale, shift = e.chunk(2, dim=1)
            h = self.out_norm(h) * (1 + scale) + shift
        else:
            h = self.out_norm(h + e)
        h = self.out_conv(self.dropout(F.silu(h)))
        return self.skip(x) + h


class AttentionBlock(nn.Module):
    """Multi-head self-attention over pixels (written with matmul/softmax for a plain ONNX graph)."""

    def __init__(self, channels: int, head_channels: int, groups: int):
        super().__init__()
        self.heads = max(1, channels // head_channels)
        if channels % self.heads:
            raise UNetConfigError(f"{channels} channels cannot be split into {self.heads} heads")
        self.norm = _norm(channels, groups)
        self.qkv = nn.Conv2d(channels, 3 * channels, 1)
        self.proj = _zero(nn.Conv2d(channels, channels, 1))

    def forward(self, x: torch.Tensor, emb: torch.Tensor | None = None) -> torch.Tensor:
        b, c, h, w = x.shape
        d = c // self.heads
        qkv = self.qkv(self.norm(x)).reshape(b * self.heads, 3 * d, h * w)
        q, k, v = qkv.chunk(3, dim=1)
        weights = torch.softmax(torch.bmm(q.transpose(1, 2), k) / math.sqrt(d), dim=-1)
        out = torch.bmm(v, weights.transpose(1, 2)).reshape(b, c, h, w)
        return x + self.proj(out)


class Downsample(nn.Module):
    def __init__(self, channels: int):
        super().__init__()
        self.conv = nn.Conv2d(channels, channels, 3, stride=2, padding=1)

    def forward(self, x, emb=None):
        return self.conv(x)


class Upsample(nn.Module):
    def __init__(self, channels: int):
        super().__init__()
        self.conv = nn.Conv2d(channels, channels, 3, padding=1)

    def forward(self, x, emb=None):
        return self.conv(F.interpolate(x, scale_factor=2.0, mode="nearest"))


class _Sequence(nn.ModuleList):
    def forward(self, x, emb):
        for layer in self:
            x = layer(x, emb)
        return x


class UNet(nn.Module):
    """``forward(x [B, 1 + history, H, W], c_noise [B]) -> [B, 1, H, W]``."""

    def __init__(self, config: UNetConfig):
        super().__init__()
        self.config = config
        cfg = config
        mc, groups = cfg.model_channels, cfg.norm_groups
        emb_ch = 4 * mc
        self.embed = nn.Sequential(nn.Linear(mc, emb_ch), nn.SiLU(), nn.Linear(emb_ch, emb_ch))
        p = cfg.patch_size
        self.stem = nn.Conv2d(cfg.in_channels * p * p, mc, 3, padding=1)
        resolution = cfg.image_size // p
        skips = [mc]
        ch = mc
        self.down = nn.ModuleList()
        for level, mult in enumerate(cfg.channel_mult):
            for _ in range(cfg.num_res_blocks):
                layers = [ResBlock(ch, emb_ch, mult * mc, cfg.dropout, cfg.use_scale_shift_norm, groups)]
                ch = mult * mc
                if resolution in cfg.attention_resolutions:
                    layers.append(AttentionBlock(ch, cfg.num_head_channels, groups))
                self.down.append(_Sequence(layers))
                skips.append(ch)
            if level != len(cfg.channel_mult) - 1:
                if cfg.resblock_updown:
                    down = ResBlock(ch, emb_ch, ch, cfg.dropout, cfg.use_scale_shift_norm, groups, "down")
                else:
                    down = Downsample(ch)
                self.down.append(_Sequence([down]))
                skips.append(ch)
                resolution //= 2
        self.middle = _Sequence(
            [
                ResBlock(ch, emb_ch, ch, cfg.dropout, cfg.use_scale_shift_norm, groups),
                AttentionBlock(ch, cfg.num_head_channels, groups),
                ResBlock(ch, emb_ch, ch, cfg.dropout, cfg.use_scale_shift_norm, groups),
            ]
        )
        self.up = nn.ModuleList()
        for level, mult in list(enumerate(cfg.channel_mult))[::-1]:
            for i in range(cfg.num_res_blocks + 1):
                layers = [ResBlock(ch + skips.pop(), emb_ch, mult * mc, cfg.dropout, cfg.use_scale_shift_norm, groups)]
                ch = mult * mc
                if resolution in cfg.attention_resolutions:
                    layers.append(AttentionBlock(ch, cfg.num_head_channels, groups))
                if level and i == cfg.num_res_blocks:
                    if cfg.resblock_updown:
                        layers.append(ResBlock(ch, emb_ch, ch, cfg.dropout, cfg.use_scale_shift_norm, groups, "up"))
                    else:
                        layers.append(Upsample(ch))
                    resolution *= 2
                self.up.append(_Sequence(layers))
        self.out_norm = _norm(ch, groups)
        self.out_conv = _zero(nn.Conv2d(ch, cfg.out_channels * p * p, 3, padding=1))

    def forward(self, x: torch.Tensor, c_noise: torch.Tensor) -> torch.Tensor:
        cfg = self.config
        emb = self.embed(sinusoidal_embedding(c_noise * cfg.embedding_scale, cfg.model_channels))
        if cfg.patch_size > 1:
            x = F.pixel_unshuffle(x, cfg.patch_size)
        h = self.stem(x)
        skips = [h]
        for block in self.down:
            h = block(h, emb)
            skips.append(h)
        h = self.middle(h, emb)
        for block in self.up:
            h = block(torch.cat([h, skips.pop()], dim=1), emb)
        h = self.out_conv(F.silu(self.out_norm(h)))
        if cfg.patch_size > 1:
            h = F.pixel_shuffle(h, cfg.patch_size)
        return h


def build_unet(config: UNetConfig) -> UNet:
    return UNet(config)


__all__ = [
    "PRESETS",
    "UNet",
    "UNetConfig",
    "UNetConfigError",
    "build_unet",
    "count_parameters",
    "preset_config",
    "sinusoidal_embedding",
]
