"""Files of a training run: the checkpoint (format, RNG state, dataset identity), the model it holds, log.csv."""

from __future__ import annotations

import csv
import hashlib
import os
import random
import subprocess
from pathlib import Path

import numpy as np
import torch

from ..data.dataset import DatasetSplit, read_meta
from .consistency import ConsistencyFunction
from .edm import DiffusionConfig, EDMDenoiser
from .train_config import TrainingError
from .unet import UNet, UNetConfig

CHECKPOINT_FORMAT = "radar_diffusion_ros.checkpoint/1"


def git_revision() -> str:
    """``git describe`` of the source tree this package runs from, or "unknown"."""
    here = Path(__file__).resolve().parent
    try:
        result = subprocess.run(
            ["git", "-C", str(here), "describe", "--always", "--dirty", "--tags"],
            capture_output=True,
            text=True,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return result.stdout.strip() if result.returncode == 0 and result.stdout.strip() else "unknown"


def dataset_identity(root: str | Path) -> dict:
    """Path, content hash (dataset.json and the training arrays), frame count and metadata of a dataset."""
    root = Path(root)
    meta = read_meta(root)
    split = DatasetSplit(root, "train")
    digest = hashlib.sha256((root / "dataset.json").read_bytes())
    for name in ("rah.npy", "bev.npy", "sequence.npy"):
        with open(root / "train" / name, "rb") as stream:
            for chunk in iter(lambda s=stream: s.read(1 << 22), b""):
                digest.update(chunk)
    return {
        "path": str(root.resolve()),
        "sha256": digest.hexdigest(),
        "frames": len(split),
        "grid": meta.grid.to_dict(),
        "rah_params": meta.rah_params,
        "array_orientation": meta.array_orientation,
        "bev_params": meta.bev_params,
        "provenance": meta.provenance,
    }


def _numpy_state_to_lists(state) -> list:
    return [
        state[0],
        torch.from_numpy(np.asarray(state[1], dtype=np.int64)),
        int(state[2]),
        int(state[3]),
        float(state[4]),
    ]


def _numpy_state_from_lists(values) -> tuple:
    return (values[0], np.asarray(values[1].numpy(), dtype=np.uint32), values[2], values[3], values[4])


def rng_states() -> dict:
    """The global torch, numpy, python (and CUDA) generator states, in a form ``torch.load(weights_only)`` reads."""
    state = {
        "torch": torch.get_rng_state(),
        "numpy": _numpy_state_to_lists(np.random.get_state()),
        "python": random.getstate(),
    }
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def restore_rng_states(state: dict) -> None:
    torch.set_rng_state(state["torch"])
    np.random.set_state(_numpy_state_from_lists(state["numpy"]))
    version, internal, gauss = state["python"]
    random.setstate((version, tuple(internal), gauss))
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def load_checkpoint(path: str | Path) -> dict:
    path = Path(path)
    try:
        checkpoint = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise TrainingError(f"{path}: checkpoint not found") from None
    except Exception as exc:
        raise TrainingError(f"{path}: unreadable checkpoint ({type(exc).__name__})") from None
    if not isinstance(checkpoint, dict) or checkpoint.get("format") != CHECKPOINT_FORMAT:
        raise TrainingError(f"{path}: not a radar_diffusion_ros checkpoint (format {CHECKPOINT_FORMAT})")
    return checkpoint


def build_model(checkpoint: dict, weights: str = "ema") -> EDMDenoiser | ConsistencyFunction:
    """The EDM denoiser or consistency function of a checkpoint, with its ``ema`` or ``model`` weights."""
    net = UNet(UNetConfig.from_dict(checkpoint["net_config"]))
    net.load_state_dict(checkpoint[weights])
    diffusion = DiffusionConfig.from_dict(checkpoint["diffusion"])
    model = EDMDenoiser(net, diffusion) if checkpoint["kind"] == "edm" else ConsistencyFunction(net, diffusion)
    return model.eval().requires_grad_(False)


def save_atomically(obj, path: Path) -> None:
    """``torch.save`` to a temporary file, then rename: an interrupted save never leaves half a checkpoint."""
    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def read_log(path: str | Path) -> tuple[list[str], list[dict]]:
    """Comment lines and rows of a training ``log.csv``."""
    comments, lines = [], []
    for line in Path(path).read_text().splitlines():
        (comments if line.startswith("#") else lines).append(line)
    rows = list(csv.DictReader(lines))
    return comments, rows


def truncate_log(path: Path, step: int) -> None:
    """Drop log rows past ``step``, so a resumed run's log reads like an uninterrupted one."""
    if not path.exists():
        return
    keep = []
    for line in path.read_text().splitlines():
        if line.startswith("#") or line.startswith("step,"):
            keep.append(line)
        elif int(line.split(",", 1)[0]) <= step:
            keep.append(line)
    path.write_text("\n".join(keep) + "\n")
