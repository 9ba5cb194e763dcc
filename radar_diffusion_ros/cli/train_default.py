"""``radar-diffusion train-default``: reproduce the shipped default model in one command.

EDM teacher of the small preset, consistency distillation, export of ``default_edm.onnx`` and
``default_cd.onnx`` (threshold tuned on training frames). Defaults suit a 2-core CPU (about 2-3
hours; the command prints an estimate measured on this machine). Run the same command again to
resume after an interruption. Install the result with
``cp <out>/default_cd.onnx <out>/default_edm.onnx radar_diffusion_ros/models/``.
"""

from __future__ import annotations

import argparse

from . import CliError
from .options import settings_from_args
from .train import (
    add_occupied_weight_argument,
    add_precision_argument,
    add_scene_weights_argument,
    add_speed_arguments,
    scene_weights,
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..model.recipe import Recipe

    d = Recipe(dataset="", out="")
    parser.add_argument("--dataset", required=True, help="prepared dataset directory (with dataset.json)")
    parser.add_argument(
        "--out", required=True, help="output directory (teacher/, student/, default_*.onnx, recipe.json)"
    )
    parser.add_argument(
        "--history", type=int, default=d.history_frames, help=f"RAH frames per input (default {d.history_frames})"
    )
    parser.add_argument("--batch-size", type=int, default=d.batch_size, help=f"global batch (default {d.batch_size})")
    parser.add_argument(
        "--teacher-steps", type=int, default=d.teacher_steps, help=f"EDM teacher steps (default {d.teacher_steps})"
    )
    parser.add_argument(
        "--teacher-lr", type=float, default=d.teacher_lr, help=f"teacher RAdam lr (default {d.teacher_lr:g})"
    )
    parser.add_argument(
        "--distill-steps", type=int, default=d.distill_steps, help=f"distillation steps (default {d.distill_steps})"
    )
    parser.add_argument(
        "--distill-lr", type=float, default=d.distill_lr, help=f"distillation RAdam lr (default {d.distill_lr:g})"
    )
    parser.add_argument(
        "--ema-decay",
        type=float,
        default=d.ema_decay,
        help=f"decay of the exported EMA weights (default {d.ema_decay})",
    )
    parser.add_argument(
        "--teacher-dropout",
        type=float,
        default=d.teacher_dropout,
        help=f"dropout of the EDM teacher (default {d.teacher_dropout})",
    )
    parser.add_argument(
        "--init-teacher",
        default=None,
        metavar="MODEL",
        help="fine-tune the teacher from an EDM model (.onnx, e.g. radar_diffusion_ros/models/default_edm.onnx) "
        "or checkpoint instead of starting from random weights; its steps count in the recorded compute",
    )
    parser.add_argument(
        "--num-scales", type=int, default=d.num_scales, help=f"Karras discretisation N (default {d.num_scales})"
    )
    parser.add_argument(
        "--lpips-weights", default=None, help="local LPIPS weight file; without it the losses are MSE / L2"
    )
    add_scene_weights_argument(parser)
    add_occupied_weight_argument(parser, "--teacher-occupied-weight")
    add_occupied_weight_argument(parser, "--distill-occupied-weight", "distill_occupied_weight")
    add_speed_arguments(parser)
    parser.add_argument("--seed", type=int, default=d.seed)
    parser.add_argument("--threads", type=int, default=d.threads, help="torch threads (0 = torch default)")
    parser.add_argument("--checkpoint-every", type=int, default=d.checkpoint_every)
    add_precision_argument(parser)
    parser.add_argument("--no-tune-threshold", action="store_true", help="keep the paper's threshold 64/255")
    parser.add_argument("--no-progress", action="store_true")


def run(args: argparse.Namespace) -> int:
    from ..data.dataset import DatasetError
    from ..model.export import ExportError
    from ..model.recipe import Recipe, run_recipe
    from ..model.training import TrainingError

    recipe = settings_from_args(
        Recipe,
        args,
        history_frames=args.history,
        tune_threshold=not args.no_tune_threshold,
        scene_weights=scene_weights(args),
    )
    try:
        summary = run_recipe(recipe, progress=not args.no_progress)
    except (TrainingError, ExportError, DatasetError) as exc:
        raise CliError(str(exc)) from None
    models = summary["models"]
    print(
        f"default model ready: {models['consistency']['path']} (threshold {models['consistency']['threshold']:.3f}), "
        f"teacher {models['edm']['path']}; install with: cp {models['consistency']['path']} {models['edm']['path']} radar_diffusion_ros/models/"
    )
    return 0
