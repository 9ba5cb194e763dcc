"""``radar-diffusion gpu-recipe``: the default model on a lent CUDA machine, in a wall-clock budget (9 min).

Simulates the training set with every core, times a training step on the device, trains the EDM
teacher and distils it with the steps that fit (bf16 autocast where the GPU has it), exports both
ONNX models, evaluates them (teacher with Heun-40) and writes the model card. What to bring back is
in ``<out>/outputs`` (at most 8 files of 16 MiB: the two models, MODEL_CARD.md, evaluation.json,
gpu_recipe.json with phase times, steps and the CUDA execution provider's latency and parity,
gpu_recipe.log and two figures); the command fails with one line if they would be larger. Runs on
a CPU too (slowly; for a check of the recipe at a tiny size).
"""

from __future__ import annotations

import argparse

from . import CliError
from .options import settings_from_args


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..gpu_recipe import GPURecipeSettings

    d = GPURecipeSettings(out="")
    parser.add_argument(
        "--out", required=True, help="folder: work/ (dataset, checkpoints) and outputs/ (to bring back)"
    )
    parser.add_argument(
        "--budget-s", type=float, default=d.budget_s, help=f"wall-clock budget in s (default {d.budget_s:g})"
    )
    parser.add_argument(
        "--reserve-s",
        type=float,
        default=d.reserve_s,
        help=f"part of the budget kept for export, evaluation and card (default {d.reserve_s:g})",
    )
    parser.add_argument(
        "--sequences", type=int, default=d.sequences, help=f"sequences per scene kind (default {d.sequences})"
    )
    parser.add_argument("--frames", type=int, default=d.frames, help=f"frames per sequence (default {d.frames})")
    parser.add_argument("--scenes", default=d.scenes, help="comma-separated scene kinds")
    parser.add_argument("--seed", type=int, default=d.seed)
    parser.add_argument("--max-steps", type=int, default=0, help="cap of the teacher's and the distillation's steps")
    parser.add_argument("--workers", type=int, default=0, help="simulation processes (default 0: every core)")
    parser.add_argument("--batch-size", type=int, default=d.batch_size, help=f"global batch (default {d.batch_size})")
    parser.add_argument("--precision", choices=("auto", "fp32", "bf16", "fp16"), default="auto")
    parser.add_argument("--device", choices=("auto", "cpu", "cuda"), default="auto")
    parser.add_argument(
        "--eval-stride",
        type=int,
        default=d.eval_stride,
        help=f"evaluate every N-th test frame (default {d.eval_stride})",
    )
    parser.add_argument(
        "--threshold-frames", type=int, default=d.threshold_frames, help="training frames for threshold tuning"
    )
    parser.add_argument("--provider-repeats", type=int, default=d.provider_repeats, help="timed runs per provider")
    parser.add_argument("--progress", action="store_true", help="tqdm progress bars while training")


def run(args: argparse.Namespace) -> int:
    from ..gpu_recipe import GPURecipeError, GPURecipeSettings, run_gpu_recipe
    from ..model.train_config import TrainingError

    try:
        settings = settings_from_args(GPURecipeSettings, args)
        record = run_gpu_recipe(settings)
    except (GPURecipeError, TrainingError) as exc:
        raise CliError(str(exc)) from None
    files = ", ".join(f"{f['name']} ({f['bytes'] / 2**20:.1f} MiB)" for f in record["outputs"])
    print(f"gpu-recipe outputs in {args.out}/outputs: {files}")
    return 0
