"""ONNX export of the consistency function or the EDM denoiser, with the metadata the runner reads.

Graph: inputs ``noisy_bev`` float32 [B, 1, H, W] (model scale, i.e. 2 bev - 1 plus noise),
``sigma`` float32 [B], ``rah`` float32 [B, history, H, W] (model scale, 2 rah - 1); output
``denoised_bev`` float32 [B, 1, H, W] (model scale). The batch is dynamic. Preconditioning is part
of the graph. One JSON string under the ``metadata_props`` key ``radar_diffusion_ros`` describes
the model (see ``build_metadata``).
"""

from __future__ import annotations

import datetime
import json
import warnings
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ..data.dataset import LEGACY_ARRAY_ORIENTATION
from ..grid import PolarGrid
from . import sampling
from .checkpoint import build_model, git_revision, load_checkpoint
from .consistency import ConsistencyFunction
from .edm import EDMDenoiser
from .runner import INPUT_NAMES, METADATA_FORMAT, METADATA_KEY, OUTPUT_NAME

DEFAULT_OPSET = 17
PARITY_TOLERANCE = 1e-3


class ExportError(RuntimeError):
    """A model that cannot be exported or whose ONNX graph does not reproduce torch."""


class _Graph(nn.Module):
    def __init__(self, model: nn.Module):
        super().__init__()
        self.model = model

    def forward(self, noisy_bev, sigma, rah):
        return self.model(noisy_bev, sigma, rah)


def build_metadata(model: EDMDenoiser | ConsistencyFunction, grid: PolarGrid, **extra) -> dict:
    """The metadata dict of an exported model; ``extra`` adds or overrides entries (training, teacher, ...)."""
    cfg, diffusion = model.net.config, model.config
    kind = "edm" if isinstance(model, EDMDenoiser) else "consistency"
    h, w = grid.shape
    metadata = {
        "format": METADATA_FORMAT,
        "kind": kind,
        "preset": cfg.preset,
        "net": cfg.to_dict(),
        "parameters": sum(p.numel() for p in model.parameters()),
        "grid": grid.to_dict(),
        "history_frames": cfg.history_frames,
        "in_channels": cfg.in_channels,
        "inputs": {
            "noisy_bev": ["batch", 1, h, w],
            "sigma": ["batch"],
            "rah": ["batch", cfg.history_frames, h, w],
        },
        "outputs": {OUTPUT_NAME: ["batch", 1, h, w]},
        "sigma_min": diffusion.sigma_min,
        "sigma_max": diffusion.sigma_max,
        "sigma_data": diffusion.sigma_data,
        "rho": diffusion.rho,
        "rah_normalization": dict(sampling.RAH_NORMALIZATION),
        "bev_normalization": dict(sampling.BEV_NORMALIZATION),
        # The samplers clamp every denoised estimate to this range (runner.py; older models: no clamp).
        "denoised_range": list(sampling.DENOISED_RANGE),
        "rah_params": {},
        "threshold": sampling.DEFAULT_THRESHOLD,
        "default_steps": 1 if kind == "consistency" else 40,
        "training": {},
        "source_revision": git_revision(),
        "exported": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "torch_version": torch.__version__,
    }
    metadata.update(extra)
    return metadata


def export_model(
    model: EDMDenoiser | ConsistencyFunction,
    path: str | Path,
    metadata: dict,
    opset: int = DEFAULT_OPSET,
    check: bool = True,
) -> dict:
    """Write ``model`` as ONNX with ``metadata``; with ``check`` compare onnxruntime and torch (<= 1e-3)."""
    import onnx

    if opset < 17:
        raise ExportError(f"opset must be >= 17, got {opset}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    model = model.eval().cpu()
    cfg = model.net.config
    h, w = metadata["grid"]["num_range_bins"], metadata["grid"]["num_azimuth_bins"]
    example = (
        torch.zeros(2, 1, h, w),
        torch.full((2,), float(model.config.sigma_max)),
        torch.zeros(2, cfg.history_frames, h, w),
    )
    tmp = path.with_name(path.name + ".tmp")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(
            _Graph(model),
            example,
            str(tmp),
            dynamo=False,
            opset_version=opset,
            input_names=list(INPUT_NAMES),
            output_names=[OUTPUT_NAME],
            dynamic_axes={name: {0: "batch"} for name in (*INPUT_NAMES, OUTPUT_NAME)},
        )
    # torch's exporter can leave the model in training mode: dropout would then spoil the parity check.
    model.eval()
    proto = onnx.load(str(tmp))
    metadata = dict(metadata, opset=opset)
    if check:
        metadata["parity_max_abs_error"] = parity_error(model, str(tmp), (h, w))
        if metadata["parity_max_abs_error"] > PARITY_TOLERANCE:
            tmp.unlink(missing_ok=True)
            raise ExportError(
                f"onnxruntime differs from torch by {metadata['parity_max_abs_error']:.2e} (> {PARITY_TOLERANCE})"
            )
    entry = proto.metadata_props.add()
    entry.key = METADATA_KEY
    entry.value = json.dumps(metadata)
    proto.producer_name = "radar_diffusion_ros"
    onnx.checker.check_model(proto)
    onnx.save(proto, str(tmp))
    tmp.replace(path)
    return metadata


def parity_error(model: nn.Module, onnx_path: str, shape: tuple[int, int], sigmas=None, seed: int = 0) -> float:
    """Max abs difference of onnxruntime and torch on random inputs at several sigmas (incl. min and max)."""
    import onnxruntime as ort

    cfg = model.net.config
    model.eval()
    sigmas = sigmas or [model.config.sigma_min, 0.02, 0.5, 2.0, 10.0, model.config.sigma_max]
    session = ort.InferenceSession(onnx_path, providers=["CPUExecutionProvider"])
    g = torch.Generator().manual_seed(seed)
    worst = 0.0
    n = len(sigmas)
    sigma = torch.tensor(sigmas, dtype=torch.float32)
    x = (
        torch.randn(n, 1, *shape, generator=g) * sigma.reshape(-1, 1, 1, 1)
        + (torch.rand(n, 1, *shape, generator=g) > 0.9) * 2.0
        - 1.0
    )
    rah = torch.rand(n, cfg.history_frames, *shape, generator=g) * 2 - 1
    with torch.no_grad():
        expected = model(x, sigma, rah).numpy()
    got = session.run([OUTPUT_NAME], {"noisy_bev": x.numpy(), "sigma": sigma.numpy(), "rah": rah.numpy()})[0]
    worst = max(worst, float(np.max(np.abs(got - expected))))
    return worst


def export_checkpoint(
    checkpoint_path: str | Path,
    out_path: str | Path,
    weights: str = "ema",
    threshold: float | None = None,
    opset: int = DEFAULT_OPSET,
    sample_thresholds: dict[int, float] | None = None,
    peak_threshold: float = 0.0,
) -> dict:
    """Export a training checkpoint (EDM teacher or consistency model) to ONNX; returns the metadata.

    ``sample_thresholds``: K -> the threshold tuned for the mean of K samples (``num_samples = K``).
    ``peak_threshold``: faint local maxima above it are points too (occupancy.py); 0: off.
    Paths are stored by name only, so the model names no folder of the training machine.
    """
    checkpoint = load_checkpoint(checkpoint_path)
    if weights not in ("ema", "model"):
        raise ExportError(f"weights must be 'ema' or 'model', got {weights!r}")
    model = build_model(checkpoint, weights)
    dataset = checkpoint["dataset"]
    config = checkpoint["train_config"]
    training = {
        "checkpoint": Path(checkpoint_path).name,
        "weights": weights,
        "dataset": Path(dataset["path"]).name,
        "dataset_sha256": dataset["sha256"],
        "frames": dataset["frames"],
        "steps": int(checkpoint["step"]),
        "batch_size": config["batch_size"],
        "lr": config["lr"],
        "ema_decay": config["ema_decay"],
        "seed": config["seed"],
        "flip": config["flip"],
        "loss": checkpoint["loss_used"],
        "elapsed_s": round(float(checkpoint.get("elapsed_s", 0.0)), 1),
        "precision": checkpoint.get("precision", "fp32"),
        "hardware": checkpoint.get("hardware", "not recorded"),
        "source_revision": checkpoint.get("source_revision", "unknown"),
    }
    if checkpoint.get("initialized_from"):
        training["initialized_from"] = checkpoint["initialized_from"]
    extra = {
        "array_orientation": dataset.get("array_orientation", LEGACY_ARRAY_ORIENTATION),
        "rah_params": dataset.get("rah_params", {}),
        "bev_params": dataset.get("bev_params", {}),
        "training": training,
        "loss": checkpoint["loss_used"],
        "steps": int(checkpoint["step"]),
    }
    if checkpoint["kind"] == "consistency":
        teacher = checkpoint.get("teacher")
        extra["teacher"] = {**teacher, "path": Path(teacher["path"]).name} if teacher and "path" in teacher else teacher
        extra["num_scales"] = config["num_scales"]
        extra["target_ema"] = config["target_ema"]
    if threshold is not None:
        if not 0.0 < threshold < 1.0:
            raise ExportError(f"threshold must be in (0, 1), got {threshold}")
        extra["threshold"] = float(threshold)
    if peak_threshold:
        if not 0.0 < peak_threshold < extra.get("threshold", sampling.DEFAULT_THRESHOLD):
            raise ExportError(f"peak_threshold must be in (0, threshold), got {peak_threshold}")
        extra["peak_threshold"] = float(peak_threshold)
    if sample_thresholds:
        if not all(int(k) > 1 and 0.0 < float(t) < 1.0 for k, t in sample_thresholds.items()):
            raise ExportError(f"sample thresholds must map K > 1 to (0, 1), got {sample_thresholds}")
        extra["sample_thresholds"] = {str(int(k)): float(t) for k, t in sorted(sample_thresholds.items())}
    metadata = build_metadata(model, PolarGrid.from_dict(dataset["grid"]), **extra)
    return export_model(model, out_path, metadata, opset=opset)
