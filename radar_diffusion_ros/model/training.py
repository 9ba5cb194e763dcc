"""Training entry point: EDM teacher (``mode="edm"``) and consistency distillation (``mode="cd"``).

One process trains on CPU or one GPU; ``torchrun`` starts several (DistributedDataParallel, NCCL
on GPUs, gloo on CPU) with a ``DistributedSampler`` over the training split. ``batch_size`` is the
global batch; every process takes ``batch_size / world_size`` frames of it.

Files in ``out``: ``checkpoint.pt`` (model, EMA, [target], optimizer, RNG states, data order,
step, losses used, dataset identity), ``log.csv`` (its first line names the loss actually used),
``loss.png``, ``preview.png`` (RAH, target and prediction of a few frames) and ``run.json``.

The pieces: ``train_config`` (settings), ``checkpoint`` (files of a run), ``distributed``
(torchrun set-up), ``trainer`` (the loop both share), ``training_plots``; here the two trainers.
"""

from __future__ import annotations

import copy
import signal
import threading
from pathlib import Path

from ..grid import PolarGrid
from .checkpoint import CHECKPOINT_FORMAT, build_model, dataset_identity, git_revision, load_checkpoint, read_log
from .consistency import ConsistencyFunction, consistency_distillation_loss
from .distributed import DistInfo, init_distributed
from .edm import DiffusionConfig, EDMDenoiser, edm_loss
from .lpips import file_sha256
from .onnx_weights import OnnxWeightsError, model_from_onnx
from .train_config import MODES, TrainConfig, TrainingError
from .trainer import Trainer, ema_update
from .training_plots import plot_loss
from .unet import UNet, UNetConfig, preset_config


class EDMTrainer(Trainer):
    """The EDM teacher: a fresh U-Net of the preset, EDM's weighted MSE (+ LPIPS with weights)."""

    kind = "edm"
    command = "train"
    title = "EDM teacher"

    def _build_model(self) -> EDMDenoiser:
        cfg = self.config
        h, _ = self.grid.shape
        try:
            self.net_config = preset_config(
                cfg.preset, history_frames=cfg.history_frames, image_size=h, dropout=cfg.dropout
            )
        except ValueError as exc:
            raise TrainingError(str(exc)) from None
        self.diffusion = DiffusionConfig()
        model = EDMDenoiser(UNet(self.net_config), self.diffusion)
        self.initialized_from = None
        if cfg.init_weights and (cfg.restart or not self.checkpoint_path.exists()):
            self.initialized_from = self._load_init_weights(model)
        return model

    def _load_init_weights(self, model: EDMDenoiser) -> dict:
        """Copy an exported EDM model's or an EDM checkpoint's weights into ``model``; returns their lineage."""
        path = Path(self.config.init_weights)
        try:
            if path.suffix == ".onnx":
                source, metadata = model_from_onnx(path)
                training = metadata.get("training", {})
                kind, net_config, diffusion = metadata["kind"], source.net.config, source.config
                grid, state = metadata["grid"], source.net.state_dict()
                steps = int(metadata.get("steps", training.get("steps", 0)))
                lineage, elapsed_s = training.get("initialized_from"), training.get("elapsed_s", 0.0)
                precision = training.get("precision", "fp32")
                hardware = training.get("hardware", "not recorded")
            else:
                checkpoint = load_checkpoint(path)
                kind, net_config = checkpoint["kind"], UNetConfig.from_dict(checkpoint["net_config"])
                diffusion = DiffusionConfig.from_dict(checkpoint["diffusion"])
                grid, state = checkpoint["dataset"]["grid"], checkpoint["ema"]
                steps = int(checkpoint["step"])
                lineage, elapsed_s = checkpoint.get("initialized_from"), checkpoint.get("elapsed_s", 0.0)
                precision = checkpoint.get("precision", "fp32")
                hardware = checkpoint.get("hardware", "not recorded")
        except OnnxWeightsError as exc:
            raise TrainingError(f"--init-weights: {exc}") from None
        if kind != "edm":
            raise TrainingError(f"--init-weights {path}: is a {kind} model, the teacher starts from an EDM one")
        mine, theirs = self.net_config.to_dict(), net_config.to_dict()
        changed = [k for k in mine if k != "dropout" and mine[k] != theirs.get(k)]
        if changed:
            raise TrainingError(
                f"--init-weights {path}: its network differs from preset {self.config.preset!r} in {', '.join(changed)}"
            )
        if not PolarGrid.from_dict(grid).matches(self.grid):
            raise TrainingError(f"--init-weights {path}: trained on another grid than {self.config.dataset}")
        noise = ("sigma_min", "sigma_max", "sigma_data", "rho")
        if any(getattr(diffusion, k) != getattr(self.diffusion, k) for k in noise):
            raise TrainingError(f"--init-weights {path}: its noise schedule differs from this trainer's")
        model.net.load_state_dict(state)
        total_steps = steps + int((lineage or {}).get("total_steps", 0))
        total_s = float(elapsed_s) + float((lineage or {}).get("total_elapsed_s", 0.0))
        earlier = list((lineage or {}).get("history", []))
        if lineage and not earlier:  # a lineage from before the history was kept: its one known segment
            earlier = [
                {
                    "name": lineage.get("name"),
                    "steps": lineage.get("steps"),
                    "precision": lineage.get("precision"),
                    "hardware": "not recorded",
                }
            ]
        return {
            "name": path.name,
            "sha256": file_sha256(path),
            "steps": steps,
            "precision": precision,
            "hardware": hardware,
            "elapsed_s": round(float(elapsed_s), 1),
            "total_steps": total_steps,
            "total_elapsed_s": round(total_s, 1),
            # Every training segment before this run, oldest first: steps, precision and hardware.
            "history": earlier + [{"name": path.name, "steps": steps, "precision": precision, "hardware": hardware}],
        }

    def _extra_state(self) -> dict:
        return {"initialized_from": self.initialized_from}

    def _load_extra_state(self, checkpoint: dict) -> None:
        self.initialized_from = checkpoint.get("initialized_from")

    def _set_up_loss(self) -> str:
        cfg = self.config
        if self.lpips is not None:
            return f"{cfg.mse_weight:g}*edm_weighted_mse + {cfg.lpips_weight:g}*lpips[{self.lpips.source}]"
        return "edm_weighted_mse (no --lpips-weights given)"

    def _part_names(self) -> list[str]:
        return ["mse", "lpips"] if self.lpips is not None else ["mse"]

    def _model_loss(self, target, cond, generator, rank_slice):
        cfg = self.config
        return edm_loss(
            self.train_model,
            target,
            cond,
            generator,
            self.lpips,
            cfg.mse_weight,
            cfg.lpips_weight,
            rank_slice,
            cfg.occupied_weight,
        )


class CDTrainer(Trainer):
    """Consistency distillation: the student starts from the teacher's EMA weights; a target EMA of it."""

    kind = "consistency"
    command = "distill"
    title = "consistency distillation"

    def _build_model(self) -> ConsistencyFunction:
        cfg = self.config
        teacher_ckpt = load_checkpoint(cfg.teacher)
        if teacher_ckpt["kind"] != "edm":
            raise TrainingError(
                f"{cfg.teacher}: is a {teacher_ckpt['kind']} checkpoint, the teacher must be an EDM one"
            )
        # The student's dropout is its own (the reference: 0); the teacher samples in eval mode, without.
        self.net_config = UNetConfig.from_dict({**teacher_ckpt["net_config"], "dropout": cfg.dropout})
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
        self.teacher_info = {
            "path": str(Path(cfg.teacher).resolve()),
            "step": int(teacher_ckpt["step"]),
            "loss_used": teacher_ckpt["loss_used"],
            "dataset_sha256": teacher_ckpt["dataset"]["sha256"],
            "source_revision": teacher_ckpt.get("source_revision", "unknown"),
            "elapsed_s": round(float(teacher_ckpt.get("elapsed_s", 0.0)), 1),
            "precision": teacher_ckpt.get("precision", "fp32"),
            "initialized_from": teacher_ckpt.get("initialized_from"),
        }
        model = ConsistencyFunction(net, self.diffusion).to(self.dist.device)
        self.target = copy.deepcopy(model).requires_grad_(False)
        return model

    def _set_up_loss(self) -> str:
        cfg = self.config
        use_lpips = cfg.distance == "lpips" or (cfg.distance == "auto" and self.lpips is not None)
        self.distance = self.lpips if use_lpips else None
        return f"cd_lpips[{self.lpips.source}]" if use_lpips else "cd_l2 (mean squared error)"

    def _part_names(self) -> list[str]:
        return ["distance"]

    def _model_loss(self, target, cond, generator, rank_slice):
        return consistency_distillation_loss(
            self.train_model,
            self.target,
            self.teacher,
            target,
            cond,
            generator,
            self.config.num_scales,
            self.distance,
            rank_slice,
            self.config.clamp_teacher,
            self.config.occupied_weight,
        )

    def _after_optimizer_step(self) -> None:
        super()._after_optimizer_step()
        ema_update(self.target, self.model, self.config.target_ema)

    def _extra_state(self) -> dict:
        return {"target": self.target.net.state_dict()}

    def _load_extra_state(self, checkpoint: dict) -> None:
        self.target.net.load_state_dict(checkpoint["target"])


TRAINERS = {"edm": EDMTrainer, "cd": CDTrainer}


def make_trainer(config: TrainConfig, dist_info: DistInfo | None = None, progress: bool = True) -> Trainer:
    """The trainer of ``config.mode``."""
    return TRAINERS[config.mode](config, dist_info, progress)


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
        return make_trainer(config, info, progress).run()
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        info.close()


__all__ = [
    "CHECKPOINT_FORMAT",
    "MODES",
    "CDTrainer",
    "DistInfo",
    "EDMTrainer",
    "TrainConfig",
    "Trainer",
    "TrainingError",
    "build_model",
    "dataset_identity",
    "git_revision",
    "load_checkpoint",
    "make_trainer",
    "plot_loss",
    "read_log",
    "train",
]
