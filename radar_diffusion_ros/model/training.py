"""Training loops: EDM teacher (``mode="edm"``) and consistency distillation (``mode="cd"``).

One process trains on CPU or one GPU; ``torchrun`` starts several (DistributedDataParallel, NCCL
on GPUs, gloo on CPU) with a ``DistributedSampler`` over the training split. ``batch_size`` is the
global batch; every process takes ``batch_size / world_size`` frames of it. The data order is a
function of (seed, epoch) and the noise of each step a function of (seed, step), drawn for the
global batch and sliced per process, so a run with N processes follows the same trajectory as a
single process and a resumed run the same as an uninterrupted one.

Files in ``out``: ``checkpoint.pt`` (model, EMA, [target], optimizer, RNG states, data order,
step, losses used, dataset identity), ``log.csv`` (its first line names the loss actually used),
``loss.png``, ``preview.png`` (RAH, target and prediction of a few frames) and ``run.json``.
"""

from __future__ import annotations

import copy
import csv
import datetime
import hashlib
import json
import math
import os
import random
import signal
import subprocess
import threading
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ..data.dataset import DatasetError, DatasetSplit, read_meta, torch_dataset
from ..grid import PolarGrid
from .consistency import ConsistencyFunction, consistency_distillation_loss, consistency_sample_torch
from .edm import DiffusionConfig, EDMDenoiser, bev_to_model, edm_loss, edm_sample, model_to_bev, rah_to_model
from .lpips import LPIPSError, load_lpips
from .unet import UNet, UNetConfig, count_parameters, preset_config

CHECKPOINT_FORMAT = "radar_diffusion_ros.checkpoint/1"
MODES = ("edm", "cd")
# Settings that may change when a run is resumed; every other one must match the checkpoint.
RESUMABLE_CHANGES = {
    "steps",
    "checkpoint_every",
    "log_every",
    "threads",
    "device",
    "out",
    "dataset",
    "restart",
    "preview",
}


class TrainingError(RuntimeError):
    """A training run that cannot start or continue (bad data, incompatible checkpoint, ...)."""


@dataclass
class TrainConfig:
    mode: str
    dataset: str
    out: str
    preset: str = "small"
    history_frames: int = 1
    steps: int = 10_000
    batch_size: int = 16
    lr: float = 1e-5
    ema_decay: float = 0.999
    seed: int = 0
    checkpoint_every: int = 500
    log_every: int = 10
    lpips_weights: str | None = None
    mse_weight: float = 0.8
    lpips_weight: float = 0.2
    flip: bool = True
    grad_clip: float = 0.0
    threads: int = 0
    device: str = "auto"
    restart: bool = False
    preview: bool = True
    # Consistency distillation only.
    teacher: str | None = None
    num_scales: int = 40
    target_ema: float = 0.95
    distance: str = "auto"

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise TrainingError(f"mode must be one of {MODES}, got {self.mode!r}")
        for name in ("steps", "batch_size", "checkpoint_every", "log_every", "history_frames"):
            if getattr(self, name) < 1:
                raise TrainingError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not (self.lr > 0 and math.isfinite(self.lr)):
            raise TrainingError(f"lr must be a positive number, got {self.lr}")
        for name in ("ema_decay", "target_ema"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise TrainingError(f"{name} must be in [0, 1), got {getattr(self, name)}")
        if self.mode == "cd":
            if not self.teacher:
                raise TrainingError("consistency distillation needs a teacher checkpoint (--teacher)")
            if self.num_scales < 2:
                raise TrainingError(f"num_scales must be >= 2, got {self.num_scales}")
            if self.distance not in ("auto", "l2", "lpips"):
                raise TrainingError(f"distance must be auto, l2 or lpips, got {self.distance!r}")
            if self.distance == "lpips" and not self.lpips_weights:
                raise TrainingError("distance 'lpips' needs the LPIPS weight file (--lpips-weights)")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, values: dict) -> TrainConfig:
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in values.items() if k in names})


# ----------------------------------------------------------------------------------------------
# Helpers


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


def step_generator(seed: int, step: int) -> torch.Generator:
    """The generator of one step's noise, sigmas and flips: a pure function of (seed, step)."""
    return torch.Generator().manual_seed((seed * 1_000_003 + step) % (2**63))


@torch.no_grad()
def ema_update(target: nn.Module, source: nn.Module, decay: float) -> None:
    targets, sources = list(target.parameters()), [p.detach() for p in source.parameters()]
    torch._foreach_mul_(targets, decay)
    torch._foreach_add_(targets, sources, alpha=1.0 - decay)
    for t, s in zip(target.buffers(), source.buffers(), strict=True):
        t.copy_(s)


def ema_decay_at(step: int, decay: float) -> float:
    """EMA decay with a warm-up so that early weights are not averaged in for long."""
    return min(decay, (1.0 + step) / (10.0 + step))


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


def _atomic_save(obj, path: Path) -> None:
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


def plot_loss(log_path: Path, png_path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    comments, rows = read_log(log_path)
    if not rows:
        return
    steps = np.array([int(r["step"]) for r in rows])
    loss = np.array([float(r["loss"]) for r in rows])
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(steps, loss, lw=0.8, alpha=0.5, label="loss (per log interval)")
    if len(loss) >= 10:
        k = max(5, len(loss) // 20)
        smooth = np.convolve(loss, np.ones(k) / k, mode="valid")
        ax.plot(steps[k - 1 :], smooth, lw=1.6, label=f"moving mean ({k})")
    ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.set_ylabel("loss")
    subtitle = comments[0].lstrip("# ") if comments else ""
    ax.set_title(f"{title}\n{subtitle}", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)
    plt.close(fig)


def write_preview(model, dataset_root: str, history: int, png_path: Path, seed: int = 0, frames: int = 4) -> None:
    """RAH, LiDAR BEV and model prediction (one-step, or Heun-18 for EDM) of a few frames as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    try:
        data = torch_dataset(dataset_root, "test", history)
    except DatasetError:
        data = torch_dataset(dataset_root, "train", history)
    picks = np.linspace(0, len(data) - 1, min(frames, len(data))).astype(int)
    rah = torch.stack([data[int(i)]["rah"] for i in picks])
    bev = torch.stack([data[int(i)]["bev"] for i in picks])
    g = torch.Generator().manual_seed(seed)
    device = next(model.parameters()).device
    cond = rah_to_model(rah).to(device)
    if isinstance(model, ConsistencyFunction):
        pred, label = consistency_sample_torch(model, cond, 1, g), "one-step"
    else:
        pred, label = edm_sample(model, cond, 18, g), "Heun-18"
    pred = model_to_bev(pred).cpu()
    fig, axes = plt.subplots(len(picks), 3, figsize=(7.5, 2.5 * len(picks)), squeeze=False)
    for row, i in enumerate(picks):
        for col, (image, name) in enumerate([(rah[row, -1], "RAH"), (bev[row, 0], "LiDAR BEV"), (pred[row, 0], label)]):
            ax = axes[row, col]
            ax.imshow(
                image.numpy(), origin="lower", cmap="magma" if col == 0 else "gray", vmin=0, vmax=1, aspect="auto"
            )
            ax.set_title(f"{name} (frame {int(i)})", fontsize=8)
            ax.set_xticks([])
            ax.set_yticks([])
    fig.supxlabel("azimuth bin", fontsize=8)
    fig.supylabel("range bin", fontsize=8)
    fig.tight_layout()
    fig.savefig(png_path, dpi=90)
    plt.close(fig)


# ----------------------------------------------------------------------------------------------
# Distributed set-up


@dataclass
class DistInfo:
    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    device: torch.device = torch.device("cpu")
    initialised: bool = False

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    def rank_slice(self) -> slice:
        return slice(self.rank, None, self.world_size) if self.world_size > 1 else slice(None)


def init_distributed(device: str = "auto") -> DistInfo:
    """Read torchrun's environment (WORLD_SIZE, RANK, LOCAL_RANK); NCCL on CUDA, gloo on CPU."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    use_cuda = device == "cuda" or (device == "auto" and torch.cuda.is_available())
    if use_cuda and not torch.cuda.is_available():
        raise TrainingError("device 'cuda' requested but torch sees no CUDA device")
    if device not in ("auto", "cpu", "cuda"):
        raise TrainingError(f"device must be auto, cpu or cuda, got {device!r}")
    dev = torch.device(f"cuda:{local_rank}") if use_cuda else torch.device("cpu")
    if use_cuda:
        torch.cuda.set_device(dev)
    info = DistInfo(rank, world, local_rank, dev)
    if world > 1:
        import torch.distributed as dist

        if not dist.is_initialized():
            dist.init_process_group(backend="nccl" if use_cuda else "gloo")
        info.initialised = True
    return info


def _barrier(info: DistInfo) -> None:
    if info.world_size > 1:
        import torch.distributed as dist

        dist.barrier()


# ----------------------------------------------------------------------------------------------
# The trainer


class Trainer:
    def __init__(self, config: TrainConfig, dist_info: DistInfo | None = None, progress: bool = True):
        self.config = config
        self.dist = dist_info or init_distributed(config.device)
        self.progress = progress and self.dist.is_main
        if config.threads:
            torch.set_num_threads(config.threads)
        if config.batch_size % self.dist.world_size:
            raise TrainingError(
                f"batch_size {config.batch_size} is not a multiple of the {self.dist.world_size} processes"
            )
        self.local_batch = config.batch_size // self.dist.world_size
        self.out = Path(config.out)
        self.checkpoint_path = self.out / "checkpoint.pt"
        self.log_path = self.out / "log.csv"
        try:
            self.dataset_info = dataset_identity(config.dataset)
            self.data = torch_dataset(config.dataset, "train", config.history_frames)
        except DatasetError as exc:
            raise TrainingError(str(exc)) from None
        self.grid = PolarGrid.from_dict(self.dataset_info["grid"])
        frames = self.dataset_info["frames"]
        self.batches_per_epoch = (frames // self.dist.world_size) // self.local_batch
        if self.batches_per_epoch < 1:
            raise TrainingError(
                f"{config.dataset}: the training split has {frames} frames, fewer than the batch size {config.batch_size}"
            )
        self._set_up_models()
        self._set_up_loss()
        self.optimizer = torch.optim.RAdam(self.net.parameters(), lr=config.lr, foreach=True)
        self.step = 0
        self.elapsed_s = 0.0
        self._resume_or_start()

    # -- models and losses

    def _set_up_models(self) -> None:
        cfg = self.config
        torch.manual_seed(cfg.seed)
        if cfg.mode == "edm":
            h, w = self.grid.shape
            try:
                self.net_config = preset_config(cfg.preset, history_frames=cfg.history_frames, image_size=h)
            except ValueError as exc:
                raise TrainingError(str(exc)) from None
            self.diffusion = DiffusionConfig()
            net = UNet(self.net_config)
            self.model = EDMDenoiser(net, self.diffusion)
            self.teacher = None
            self.teacher_info = None
        else:
            teacher_ckpt = load_checkpoint(cfg.teacher)
            if teacher_ckpt["kind"] != "edm":
                raise TrainingError(
                    f"{cfg.teacher}: is a {teacher_ckpt['kind']} checkpoint, the teacher must be an EDM one"
                )
            self.net_config = UNetConfig.from_dict(teacher_ckpt["net_config"])
            if self.net_config.history_frames != cfg.history_frames:
                raise TrainingError(
                    f"{cfg.teacher}: teacher uses {self.net_config.history_frames} RAH frames, --history is {cfg.history_frames}"
                )
            if self.net_config.preset != cfg.preset:
                raise TrainingError(
                    f"{cfg.teacher}: teacher preset is {self.net_config.preset!r}, --preset is {cfg.preset!r}"
                )
            teacher_grid = PolarGrid.from_dict(teacher_ckpt["dataset"]["grid"])
            if not teacher_grid.matches(self.grid):
                raise TrainingError(
                    f"{cfg.dataset}: grid {self.grid} differs from the teacher's training grid {teacher_grid}"
                )
            self.diffusion = DiffusionConfig.from_dict(teacher_ckpt["diffusion"])
            self.teacher = build_model(teacher_ckpt, "ema").to(self.dist.device)
            net = UNet(self.net_config)
            net.load_state_dict(teacher_ckpt["ema"])
            self.model = ConsistencyFunction(net, self.diffusion)
            self.teacher_info = {
                "path": str(Path(cfg.teacher).resolve()),
                "step": int(teacher_ckpt["step"]),
                "loss_used": teacher_ckpt["loss_used"],
                "dataset_sha256": teacher_ckpt["dataset"]["sha256"],
                "source_revision": teacher_ckpt.get("source_revision", "unknown"),
            }
        self.net = self.model.net
        self.model.to(self.dist.device)
        self.ema = copy.deepcopy(self.model).requires_grad_(False)
        self.target = copy.deepcopy(self.model).requires_grad_(False) if cfg.mode == "cd" else None
        if self.dist.world_size > 1:
            from torch.nn.parallel import DistributedDataParallel

            ids = [self.dist.device.index] if self.dist.device.type == "cuda" else None
            self.train_model = DistributedDataParallel(self.model, device_ids=ids)
        else:
            self.train_model = self.model

    def _set_up_loss(self) -> None:
        cfg = self.config
        self.lpips = None
        if cfg.lpips_weights:
            try:
                self.lpips = load_lpips(cfg.lpips_weights).to(self.dist.device)
            except LPIPSError as exc:
                raise TrainingError(str(exc)) from None
        if cfg.mode == "edm":
            if self.lpips is not None:
                self.loss_used = (
                    f"{cfg.mse_weight:g}*edm_weighted_mse + {cfg.lpips_weight:g}*lpips[{self.lpips.source}]"
                )
            else:
                self.loss_used = "edm_weighted_mse (no --lpips-weights given)"
        else:
            use_lpips = cfg.distance == "lpips" or (cfg.distance == "auto" and self.lpips is not None)
            self.distance = self.lpips if use_lpips else None
            self.loss_used = f"cd_lpips[{self.lpips.source}]" if use_lpips else "cd_l2 (mean squared error)"

    # -- checkpoints

    def _checkpoint(self) -> dict:
        model_dict = {
            "format": CHECKPOINT_FORMAT,
            "kind": "edm" if self.config.mode == "edm" else "consistency",
            "step": self.step,
            "train_config": self.config.to_dict(),
            "net_config": self.net_config.to_dict(),
            "diffusion": self.diffusion.to_dict(),
            "model": self.net.state_dict(),
            "ema": self.ema.net.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "rng": rng_states(),
            "data_order": {
                "seed": self.config.seed,
                "epoch": self.step // self.batches_per_epoch,
                "batch_in_epoch": self.step % self.batches_per_epoch,
                "batches_per_epoch": self.batches_per_epoch,
                "world_size": self.dist.world_size,
            },
            "loss_used": self.loss_used,
            "dataset": self.dataset_info,
            "teacher": self.teacher_info,
            "parameters": count_parameters(self.net),
            "elapsed_s": self.elapsed_s,
            "source_revision": self.revision,
            "saved": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        }
        if self.target is not None:
            model_dict["target"] = self.target.net.state_dict()
        return model_dict

    def save_checkpoint(self, barrier: bool = True) -> None:
        if self.dist.is_main:
            self.out.mkdir(parents=True, exist_ok=True)
            _atomic_save(self._checkpoint(), self.checkpoint_path)
        if barrier:
            _barrier(self.dist)

    def _resume_or_start(self) -> None:
        cfg = self.config
        self.revision = git_revision()
        if self.checkpoint_path.exists() and not cfg.restart:
            checkpoint = load_checkpoint(self.checkpoint_path)
            old = TrainConfig.from_dict(checkpoint["train_config"])
            differences = [
                f"{f.name} ({getattr(old, f.name)!r} -> {getattr(cfg, f.name)!r})"
                for f in fields(TrainConfig)
                if f.name not in RESUMABLE_CHANGES and getattr(old, f.name) != getattr(cfg, f.name)
            ]
            if checkpoint["dataset"]["sha256"] != self.dataset_info["sha256"]:
                differences.append("dataset content")
            if checkpoint["data_order"]["world_size"] != self.dist.world_size:
                differences.append(
                    f"process count ({checkpoint['data_order']['world_size']} -> {self.dist.world_size})"
                )
            if differences:
                raise TrainingError(
                    f"{self.checkpoint_path}: cannot resume, settings differ: {', '.join(differences)}; "
                    "use another --out or --restart"
                )
            self.net.load_state_dict(checkpoint["model"])
            self.ema.net.load_state_dict(checkpoint["ema"])
            if self.target is not None:
                self.target.net.load_state_dict(checkpoint["target"])
            self.optimizer.load_state_dict(checkpoint["optimizer"])
            restore_rng_states(checkpoint["rng"])
            self.step = int(checkpoint["step"])
            self.elapsed_s = float(checkpoint.get("elapsed_s", 0.0))
            self.resumed = True
            if self.dist.is_main:
                self._truncate_log()
        else:
            self.resumed = False
            if self.dist.is_main:
                self.out.mkdir(parents=True, exist_ok=True)
                self.log_path.unlink(missing_ok=True)
                self.checkpoint_path.unlink(missing_ok=True)
        if self.dist.is_main:
            (self.out / "run.json").write_text(
                json.dumps(
                    {
                        "config": cfg.to_dict(),
                        "net_config": self.net_config.to_dict(),
                        "parameters": count_parameters(self.net),
                        "loss_used": self.loss_used,
                        "dataset": {k: self.dataset_info[k] for k in ("path", "sha256", "frames")},
                        "teacher": self.teacher_info,
                        "world_size": self.dist.world_size,
                        "source_revision": self.revision,
                    },
                    indent=2,
                )
            )

    def _truncate_log(self) -> None:
        """Drop log rows past the checkpoint, so a resumed run's log reads like an uninterrupted one."""
        if not self.log_path.exists():
            return
        keep = []
        for line in self.log_path.read_text().splitlines():
            if line.startswith("#") or line.startswith("step,"):
                keep.append(line)
            elif int(line.split(",", 1)[0]) <= self.step:
                keep.append(line)
        self.log_path.write_text("\n".join(keep) + "\n")

    # -- one step

    def _batch(self, indices: list[int]) -> tuple[torch.Tensor, torch.Tensor]:
        items = [self.data[i] for i in indices]
        rah = torch.stack([item["rah"] for item in items])
        bev = torch.stack([item["bev"] for item in items])
        return rah, bev

    def _loss(self, rah: torch.Tensor, bev: torch.Tensor, generator: torch.Generator):
        cfg = self.config
        rank_slice = self.dist.rank_slice()
        if cfg.flip:
            flips = (torch.rand(cfg.batch_size, generator=generator) < 0.5)[rank_slice]
            rah = torch.where(flips[:, None, None, None], rah.flip(-1), rah)
            bev = torch.where(flips[:, None, None, None], bev.flip(-1), bev)
        device = self.dist.device
        cond, target = rah_to_model(rah).to(device), bev_to_model(bev).to(device)
        if cfg.mode == "edm":
            return edm_loss(
                self.train_model, target, cond, generator, self.lpips, cfg.mse_weight, cfg.lpips_weight, rank_slice
            )
        return consistency_distillation_loss(
            self.train_model,
            self.target,
            self.teacher,
            target,
            cond,
            generator,
            cfg.num_scales,
            self.distance,
            rank_slice,
        )

    def _sampler(self):
        from torch.utils.data.distributed import DistributedSampler

        return DistributedSampler(
            self.data,
            num_replicas=self.dist.world_size,
            rank=self.dist.rank,
            shuffle=True,
            seed=self.config.seed,
            drop_last=True,
        )

    def run(self) -> dict:
        """Train up to ``config.steps``; returns a summary. Saves a checkpoint when interrupted."""
        from tqdm import tqdm

        cfg = self.config
        sampler = self._sampler()
        epoch_loaded = -1
        indices: list[int] = []
        if self.dist.is_main and not self.log_path.exists():
            with open(self.log_path, "w") as stream:
                stream.write(f"# loss: {self.loss_used}\n")
                stream.write("step,epoch,loss," + ",".join(self._part_names()) + ",lr,images_per_s,elapsed_s\n")
        if self.dist.is_main:
            print(
                f"radar-diffusion {'train' if cfg.mode == 'edm' else 'distill'}: {cfg.preset} U-Net, "
                f"{count_parameters(self.net) / 1e6:.2f} M parameters, {self.dataset_info['frames']} training frames, "
                f"global batch {cfg.batch_size} on {self.dist.world_size} process(es) ({self.dist.device}), loss: {self.loss_used}"
                + (f", resuming at step {self.step}" if self.resumed else ""),
                flush=True,
            )
        bar = tqdm(total=cfg.steps, initial=self.step, disable=not self.progress, unit="step", dynamic_ncols=True)
        window: list[tuple[float, dict]] = []
        window_start = time.perf_counter()
        start_step = self.step
        try:
            while self.step < cfg.steps:
                t0 = time.perf_counter()
                epoch, batch_index = divmod(self.step, self.batches_per_epoch)
                if epoch != epoch_loaded:
                    sampler.set_epoch(epoch)
                    indices = list(sampler)
                    epoch_loaded = epoch
                picked = indices[batch_index * self.local_batch : (batch_index + 1) * self.local_batch]
                rah, bev = self._batch(picked)
                generator = step_generator(cfg.seed, self.step)
                self.train_model.train()
                loss, parts = self._loss(rah, bev, generator)
                if not torch.isfinite(loss):
                    raise TrainingError(f"loss became {float(loss)} at step {self.step}; lower --lr")
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                if cfg.grad_clip > 0:
                    nn.utils.clip_grad_norm_(self.net.parameters(), cfg.grad_clip)
                self.optimizer.step()
                ema_update(self.ema, self.model, ema_decay_at(self.step, cfg.ema_decay))
                if self.target is not None:
                    ema_update(self.target, self.model, cfg.target_ema)
                self.step += 1
                self.elapsed_s += time.perf_counter() - t0
                window.append((float(loss.detach()), parts))
                if self.step % cfg.log_every == 0 or self.step == cfg.steps:
                    self._log(window, time.perf_counter() - window_start)
                    bar.set_postfix(loss=f"{np.mean([w[0] for w in window]):.4f}")
                    window, window_start = [], time.perf_counter()
                bar.update(1)
                if self.step % cfg.checkpoint_every == 0 and self.step < cfg.steps:
                    self.save_checkpoint()
                    if self.dist.is_main:
                        plot_loss(self.log_path, self.out / "loss.png", self._title())
        except KeyboardInterrupt:
            bar.close()
            if self.step > start_step:
                # No barrier: the other processes may be gone already; every process holds the same state.
                self.save_checkpoint(barrier=False)
                if self.dist.is_main:
                    print(f"interrupted: checkpoint saved at step {self.step} in {self.checkpoint_path}", flush=True)
            raise
        bar.close()
        if self.step == start_step:  # nothing left to do: keep the checkpoint and outputs as they are
            return self._summary()
        self.save_checkpoint()
        if self.dist.is_main:
            plot_loss(self.log_path, self.out / "loss.png", self._title())
            if cfg.preview:
                write_preview(self.ema, cfg.dataset, cfg.history_frames, self.out / "preview.png", cfg.seed)
        return self._summary()

    def _summary(self) -> dict:
        return {
            "step": self.step,
            "checkpoint": str(self.checkpoint_path),
            "loss_used": self.loss_used,
            "elapsed_s": self.elapsed_s,
        }

    def _part_names(self) -> list[str]:
        if self.config.mode == "cd":
            return ["distance"]
        return ["mse", "lpips"] if self.lpips is not None else ["mse"]

    def _title(self) -> str:
        kind = "EDM teacher" if self.config.mode == "edm" else "consistency distillation"
        return f"{kind}, {self.config.preset} preset, batch {self.config.batch_size}, lr {self.config.lr:g}"

    def _log(self, window: list[tuple[float, dict]], seconds: float) -> None:
        if not self.dist.is_main or not window:
            return
        loss = float(np.mean([w[0] for w in window]))
        parts = [float(np.mean([w[1][name] for w in window])) for name in self._part_names()]
        rate = len(window) * self.config.batch_size / max(seconds, 1e-9)
        row = [self.step, self.step // self.batches_per_epoch, f"{loss:.6g}"] + [f"{p:.6g}" for p in parts]
        row += [f"{self.config.lr:g}", f"{rate:.2f}", f"{self.elapsed_s:.1f}"]
        with open(self.log_path, "a") as stream:
            stream.write(",".join(str(v) for v in row) + "\n")


def _sigterm_as_interrupt():
    """Let SIGTERM (e.g. ``kill`` of a background run) save a checkpoint like Ctrl-C does."""
    if threading.current_thread() is not threading.main_thread():
        return None

    def handler(signum, frame):
        raise KeyboardInterrupt

    return signal.signal(signal.SIGTERM, handler)


def train(config: TrainConfig, progress: bool = True) -> dict:
    """Run a training (EDM or CD) to ``config.steps``; resumes from ``out/checkpoint.pt`` when present."""
    info = init_distributed(config.device)
    previous = _sigterm_as_interrupt()
    try:
        return Trainer(config, info, progress).run()
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        if info.initialised:
            import torch.distributed as dist

            dist.destroy_process_group()


__all__ = [
    "CHECKPOINT_FORMAT",
    "DistInfo",
    "TrainConfig",
    "Trainer",
    "TrainingError",
    "build_model",
    "dataset_identity",
    "git_revision",
    "load_checkpoint",
    "plot_loss",
    "read_log",
    "train",
]
