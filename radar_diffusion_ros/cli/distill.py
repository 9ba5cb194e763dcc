"""``radar-diffusion distill``: consistency distillation of a trained EDM teacher (Song et al. 2023).

The student starts from the teacher's EMA weights; the target network is an EMA (``--target-ema``,
0.95) of the student; ``--distance lpips`` needs ``--lpips-weights`` (``auto``: LPIPS when the
weights are given, else L2). Resumes from ``<out>/checkpoint.pt``; ``torchrun`` as for ``train``.
"""

from __future__ import annotations

import argparse

from .options import add_field_options
from .train import OCCUPIED_WEIGHT_HELP, add_common_arguments, config_from_args, run_training


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..model.train_config import TrainConfig

    teacher = {"teacher": "EDM teacher checkpoint (checkpoint.pt of 'radar-diffusion train')"}
    add_field_options(parser, TrainConfig, teacher, teacher={"required": True})
    add_common_arguments(parser)
    helps = {
        "num_scales": "N of the Karras discretisation",
        "target_ema": "EMA rate mu of the target network",
        "dropout": "dropout of the student (default 0, the reference's)",
        "clamp_teacher": "clamp the teacher's denoised estimates to the data range in its Heun step",
        "distance": "consistency distance",
        "occupied_weight": OCCUPIED_WEIGHT_HELP,
    }
    add_field_options(parser, TrainConfig, helps, distance={"choices": ("auto", "l2", "lpips")})


def _teacher_preset(path: str) -> str:
    from ..model.training import TrainingError, load_checkpoint
    from . import CliError

    try:
        return load_checkpoint(path)["net_config"]["preset"]
    except TrainingError as exc:
        raise CliError(str(exc)) from None


def run(args: argparse.Namespace) -> int:
    config = config_from_args(args, "cd", preset=_teacher_preset(args.teacher))
    return run_training(config, not args.no_progress)
