"""``radar-diffusion evaluate``: the paper's Table I and Chamfer CDFs on a prepared dataset or a bag.

Parses the options into :class:`~radar_diffusion_ros.eval.evaluation_run.EvaluationSettings` (which
says what the methods are) and runs the workflow. Writes table.md / table.csv (paper Table I layout, next to the paper's numbers, and the
Chamfer decomposition into hallucination and misses per scene and range band), frames.csv (per
frame), chamfer_cdf.png, worst_frames.png (the worst frames of a scene), summary.json; they name the dataset by its folder
(relative to the working directory, else its name), never by an absolute path. ``--bag`` prepares
the recording into a temporary dataset that is removed afterwards (success or failure), or into
``<out>/dataset`` with ``--keep-dataset``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..model.providers import PROVIDERS_HELP
from . import CliError
from .options import add_threads, settings_from_args


def add_arguments(parser: argparse.ArgumentParser) -> None:
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--dataset", type=Path, help="prepared dataset directory (radar-diffusion prepare)")
    source.add_argument("--bag", type=Path, help="a ColoRadar-style bag with radar and LiDAR (prepared on the fly)")
    parser.add_argument(
        "--keep-dataset",
        action="store_true",
        help="--bag: keep the dataset prepared from the bag in <out>/dataset (default: a temporary folder, removed)",
    )
    parser.add_argument("--split", default="test", help="split to evaluate (default test)")
    parser.add_argument("--model", type=Path, help="consistency model (default: packaged default_cd.onnx)")
    parser.add_argument(
        "--teacher", type=Path, help="EDM teacher model (default: packaged default_edm.onnx when present)"
    )
    parser.add_argument(
        "--teacher-steps", type=int, default=40, help="Heun steps of the teacher (default 40, the reference's setting)"
    )
    parser.add_argument("--no-teacher", action="store_true")
    parser.add_argument(
        "--num-samples",
        type=int,
        default=4,
        help="also evaluate the one-step model on the mean of K noise seeds (default 4; 1 = off)",
    )
    _add_method_arguments(parser)


def _add_method_arguments(parser: argparse.ArgumentParser) -> None:
    """OS-CFAR, frame selection, thresholds, providers and the worst-frames figure."""
    parser.add_argument("--no-cfar", action="store_true")
    parser.add_argument(
        "--cfar-params",
        metavar="JSON|FILE",
        help="OSCFARParams to use instead of tuning: a JSON object ('{\"rd_threshold_scale\": 6}') or a JSON file "
        "(default: tuned on the training split; without one, e.g. --bag, the packaged parameters of the shipped model)",
    )
    parser.add_argument("--tune-frames", type=int, default=300, help="training frames (with ADC) used to tune OS-CFAR")
    parser.add_argument("--max-frames-per-scene", type=int, help="evaluate at most this many frames per scene")
    parser.add_argument("--stride", type=int, default=1, help="use every N-th frame")
    parser.add_argument("--scenes", help="comma-separated scene kinds to evaluate (default: every scene of the split)")
    parser.add_argument(
        "--threshold-frames",
        type=int,
        default=200,
        help="training frames to tune the K-sample threshold on when the model has none for K (default 200)",
    )
    add_threads(parser, 2)
    parser.add_argument("--providers", nargs="+", default=["CPUExecutionProvider"], help=PROVIDERS_HELP)
    parser.add_argument(
        "--compare-providers",
        nargs="+",
        default=[],
        metavar="PROVIDER",
        help="also evaluate the one-step model on each of these providers (e.g. openvino:precision=bf16) "
        "and report its CD / F-score relative to --providers",
    )
    parser.add_argument(
        "--worst-frames",
        type=int,
        default=4,
        metavar="N",
        help="draw the N frames with the largest one-step Chamfer distance of --worst-scene (default 4; 0 = off)",
    )
    parser.add_argument(
        "--worst-scene", help="scene of the worst-frames figure (default: outdoor when evaluated, else the worst one)"
    )
    parser.add_argument("--out", type=Path, default=Path("out/evaluation"))
    parser.add_argument("--quiet", action="store_true")


def run(args: argparse.Namespace) -> int:
    from ..eval.evaluation_run import EvaluationError, EvaluationSettings, run_evaluation

    try:
        paths = run_evaluation(settings_from_args(EvaluationSettings, args))
    except EvaluationError as exc:
        raise CliError(str(exc)) from None
    print(paths["markdown"].read_text())
    print(f"written: {', '.join(str(p) for p in paths.values())}")
    return 0
