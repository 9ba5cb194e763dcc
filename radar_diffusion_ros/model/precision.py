"""Mixed precision for training: which precision a device supports, autocast and (fp16) gradient scaling.

Autocast covers only the forward pass and the loss; the master weights, the optimiser state, the
EMA and the checkpoints stay fp32. ``bf16`` is the default where the hardware has it (CPUs with
AVX512-BF16 or AMX, CUDA GPUs from Ampere on); on a CUDA GPU without bf16 the default is ``fp16``
with a ``GradScaler``; elsewhere ``fp32``.
"""

from __future__ import annotations

import contextlib

import torch

from .train_config import PRECISIONS, TrainingError

_DTYPES = {"bf16": torch.bfloat16, "fp16": torch.float16}


def cpu_has_bf16() -> bool:
    """Native bf16 arithmetic on this CPU (AVX512-BF16 or AMX), as oneDNN reports it."""
    try:
        return bool(torch.backends.mkldnn.is_available() and torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        return False


def bf16_supported(device: torch.device) -> bool:
    if device.type == "cuda":
        return bool(torch.cuda.is_bf16_supported(including_emulation=False))
    return cpu_has_bf16()


def resolve_precision(requested: str, device: torch.device) -> str:
    """``auto`` -> the best this device supports; an explicit choice is checked against the device."""
    if requested not in PRECISIONS:
        raise TrainingError(f"precision must be one of {PRECISIONS}, got {requested!r}")
    if requested == "auto":
        if bf16_supported(device):
            return "bf16"
        return "fp16" if device.type == "cuda" else "fp32"
    if requested == "fp16" and device.type != "cuda":
        raise TrainingError("precision fp16 needs a CUDA device (on a CPU use bf16 or fp32)")
    if requested == "bf16" and device.type == "cuda" and not bf16_supported(device):
        raise TrainingError(f"{torch.cuda.get_device_name(device)} has no bf16; use --precision fp16 or fp32")
    return requested


def describe_precision(precision: str, device: torch.device) -> str:
    """One line for logs: what the precision means on this device."""
    if precision == "fp32":
        return "fp32"
    native = bf16_supported(device) if precision == "bf16" else True
    scaler = " with gradient scaling" if precision == "fp16" else ""
    emulated = (
        ""
        if native
        else " (no native bf16 on this CPU: torch emulates it, measured 20x slower than fp32 on an AVX2 CPU; use fp32)"
    )
    return f"{precision} autocast{scaler} (fp32 master weights){emulated}"


class MixedPrecision:
    """Autocast around forward and loss, and the backward / optimiser step that go with it."""

    def __init__(self, precision: str, device: torch.device):
        self.precision = precision
        self.device = device
        self.scaler = torch.amp.GradScaler("cuda") if precision == "fp16" else None

    def autocast(self):
        if self.precision == "fp32":
            return contextlib.nullcontext()
        return torch.autocast(self.device.type, dtype=_DTYPES[self.precision])

    def backward(self, loss: torch.Tensor) -> None:
        (self.scaler.scale(loss) if self.scaler is not None else loss).backward()

    def unscale(self, optimizer: torch.optim.Optimizer) -> None:
        """Bring the gradients to their true scale (before clipping them)."""
        if self.scaler is not None:
            self.scaler.unscale_(optimizer)

    def step(self, optimizer: torch.optim.Optimizer) -> None:
        if self.scaler is None:
            optimizer.step()
            return
        self.scaler.step(optimizer)
        self.scaler.update()

    def state_dict(self) -> dict:
        return self.scaler.state_dict() if self.scaler is not None else {}

    def load_state_dict(self, state: dict) -> None:
        """Restore the fp16 loss scale; a checkpoint of another precision leaves the fresh scaler as it is."""
        if self.scaler is not None and state:
            self.scaler.load_state_dict(state)
