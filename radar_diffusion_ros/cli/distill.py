"""``radar-diffusion distill``: consistency distillation of a trained EDM teacher (Song et al. 2023).

The student starts from the teacher's EMA weights; the target network is an EMA (``--target-ema``,
0.95) of the student; ``--distance lpips`` needs ``--lpips-weights`` (``auto``: LPIPS when the
weights are given, else L2). Resumes from ``<out>/checkpoint.pt``; ``torchrun`` as for ``train``.
"""

from __future__ import annotations

import argparse

from .train import add_common_arguments, add_occupied_weight_argument, config_from_args, run_training


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--teacher", required=True, help="EDM teacher checkpoint (checkpoint.pt of 'radar-diffusion train')"
    )
    add_common_arguments(parser, "cd")
    parser.add_argument("--num-scales", type=int, default=40, help="N of the Karras discretisation (default 40)")
    parser.add_argument(
        "--target-ema", type=float, default=0.95, help="EMA rate mu of the target network (default 0.95)"
    )
    parser.add_argument(
        "--dropout", type=float, default=None, help="dropout of the student (default 0, the reference's)"
    )
    parser.add_argument(
        "--no-clamp-teacher",
        action="store_true",
        help="do not clamp the teacher's denoised estimates to the data range in its Heun step",
    )
    parser.add_argument(
        "--distance", choices=("auto", "l2", "lpips"), default="auto", help="consistency distance (default auto)"
    )
    add_occupied_weight_argument(parser)


def _teacher_preset(path: str) -> str:
    from ..model.training import TrainingError, load_checkpoint
    from . import CliError

    try:
        return load_checkpoint(path)["net_config"]["preset"]
    except TrainingError as exc:
        raise CliError(str(exc)) from None


def run(args: argparse.Namespace) -> int:
    config = config_from_args(args, "cd", preset=_teacher_preset(args.teacher), clamp_teacher=not args.no_clamp_teacher)
    return run_training(config, not args.no_progress)
