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
from .options import add_field_options, settings_from_args
from .train import SHARED_HELPS, SHARED_KEYWORDS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..gpu_recipe import GPURecipeSettings

    helps = {
        "out": "folder: work/ (dataset, checkpoints) and outputs/ (to bring back)",
        "budget_s": "wall-clock budget in s",
        "reserve_s": "part of the budget kept for export, evaluation and card",
        "sequences": "sequences per scene kind",
        "frames": "frames per sequence",
        "scenes": "comma-separated scene kinds",
        "seed": "random seed of simulation and training",
        "max_steps": "cap of the teacher's and the distillation's steps (0: what the budget allows)",
        "workers": "simulation processes (0: every core)",
        "batch_size": "global batch",
        "precision": SHARED_HELPS["precision"],
        "device": "where to train",
        "eval_stride": "evaluate every N-th test frame",
        "threshold_frames": "training frames for threshold tuning",
        "provider_repeats": "timed runs per provider",
        "progress": "tqdm progress bars while training",
    }
    add_field_options(parser, GPURecipeSettings, helps, out={"required": True}, **SHARED_KEYWORDS)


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
