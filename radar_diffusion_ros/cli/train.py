"""``radar-diffusion train``: train the EDM teacher on a prepared (RAH, BEV) dataset.

Resumes from ``<out>/checkpoint.pt`` when it exists (``--restart`` starts over). Several processes:
``torchrun --nproc-per-node N -m radar_diffusion_ros.cli train ...`` (NCCL on GPUs, gloo on CPU;
``--batch-size`` is the global batch). The paper's lr is 1e-5 for 280k steps on a GPU; a small
model trained for a few thousand steps on a CPU needs a larger one, such as 2e-4.
"""

from __future__ import annotations

import argparse

from . import CliError
from .options import settings_from_args


def add_precision_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--precision",
        choices=("auto", "fp32", "bf16", "fp16"),
        default="auto",
        help="autocast of forward and loss (weights, EMA and checkpoints stay fp32); auto (default): bf16 where "
        "the CPU (AVX512-BF16/AMX) or GPU has it, fp16 with gradient scaling on a CUDA GPU without, else fp32; "
        "a run may resume in another precision",
    )


def add_scene_weights_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--scene-weights",
        metavar="KIND=W[,KIND=W...]",
        help="draw training frames of these scene kinds W times as often as the others (e.g. outdoor=3); "
        "default: every frame equally often",
    )


def scene_weights(args: argparse.Namespace) -> dict[str, float] | None:
    from ..model.train_config import TrainingError, parse_scene_weights

    try:
        return parse_scene_weights(args.scene_weights)
    except TrainingError as exc:
        raise CliError(str(exc)) from None


def add_occupied_weight_argument(
    parser: argparse.ArgumentParser, option: str = "--occupied-weight", dest: str = "occupied_weight"
) -> None:
    parser.add_argument(
        option,
        type=float,
        default=1.0,
        dest=dest,
        help="loss weight of the BEV target's occupied pixels relative to free space (default 1: plain MSE / L2); "
        "> 1 makes the model keep thin, sparse obstacles it would otherwise leave out",
    )


def add_speed_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--compile",
        action="store_true",
        help="torch.compile (inductor) the trained network: faster steps after a compile of a minute or two "
        "(radar-diffusion benchmark-train measures it); a run may resume with or without it",
    )
    parser.add_argument("--channels-last", action="store_true", help="NHWC activations (channels_last memory format)")


def add_common_arguments(parser: argparse.ArgumentParser, mode: str) -> None:
    parser.add_argument("--dataset", required=True, help="prepared dataset directory (with dataset.json)")
    parser.add_argument("--out", required=True, help="output directory (checkpoint.pt, log.csv, loss.png, preview.png)")
    parser.add_argument("--history", type=int, default=1, help="RAH frames per input (history_frames, default 1)")
    parser.add_argument("--steps", type=int, default=10_000, help="total optimiser steps (default 10000)")
    parser.add_argument("--batch-size", type=int, default=16, help="global batch size (default 16)")
    parser.add_argument(
        "--lr",
        type=float,
        default=1e-5,
        help="RAdam learning rate (default 1e-5 as in the paper; use ~2e-4 for the small preset on a CPU)",
    )
    parser.add_argument(
        "--ema-decay", type=float, default=0.999, help="decay of the exported EMA weights (default 0.999)"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--checkpoint-every", type=int, default=500, help="steps between checkpoints (default 500)")
    parser.add_argument("--log-every", type=int, default=10, help="steps between log.csv rows (default 10)")
    parser.add_argument(
        "--lpips-weights",
        default=None,
        help="local LPIPS weight file (state dict of lpips.LPIPS(net='alex'|'vgg')); without it the loss is plain MSE",
    )
    add_scene_weights_argument(parser)
    add_speed_arguments(parser)
    parser.add_argument("--no-flip", action="store_true", help="no mirror augmentation about the boresight")
    parser.add_argument("--grad-clip", type=float, default=0.0, help="clip the gradient norm (0 = off)")
    parser.add_argument("--threads", type=int, default=0, help="torch intra-op threads (0 = torch default)")
    parser.add_argument("--device", choices=("auto", "cpu", "cuda"), default="auto")
    add_precision_argument(parser)
    parser.add_argument("--restart", action="store_true", help="ignore an existing checkpoint in --out and start over")
    parser.add_argument("--no-preview", action="store_true", help="do not write preview.png at the end")
    parser.add_argument("--no-progress", action="store_true", help="no tqdm progress bar")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", choices=("small", "paper"), default="small", help="U-Net preset (default small)")
    add_common_arguments(parser, "edm")
    parser.add_argument(
        "--dropout",
        type=float,
        default=None,
        help="dropout in the U-Net's residual blocks (default 0.1, the reference's)",
    )
    parser.add_argument(
        "--mse-weight", type=float, default=0.8, help="weight of the MSE term when LPIPS is used (default 0.8)"
    )
    parser.add_argument("--lpips-weight", type=float, default=0.2, help="weight of the LPIPS term (default 0.2)")
    parser.add_argument(
        "--init-weights",
        default=None,
        metavar="MODEL",
        help="start from an exported EDM model (.onnx, e.g. the shipped default_edm.onnx) or an EDM checkpoint.pt "
        "instead of random weights: fine-tune it on --dataset (same preset and grid)",
    )
    add_occupied_weight_argument(parser)


def config_from_args(args: argparse.Namespace, mode: str, **extra):
    """The TrainConfig of the options (fields by their option names; the inverted switches and ``extra`` set here)."""
    from ..model.training import TrainConfig, TrainingError

    try:
        return settings_from_args(
            TrainConfig,
            args,
            mode=mode,
            history_frames=args.history,
            flip=not args.no_flip,
            preview=not args.no_preview,
            scene_weights=scene_weights(args),
            **extra,
        )
    except TrainingError as exc:
        raise CliError(str(exc)) from None


def run_training(config, progress: bool) -> int:
    from ..model.training import TrainingError, train

    try:
        summary = train(config, progress=progress)
    except TrainingError as exc:
        raise CliError(str(exc)) from None
    print(f"done: step {summary['step']}, checkpoint {summary['checkpoint']}, loss: {summary['loss_used']}")
    return 0


def run(args: argparse.Namespace) -> int:
    config = config_from_args(args, "edm")
    return run_training(config, not args.no_progress)
