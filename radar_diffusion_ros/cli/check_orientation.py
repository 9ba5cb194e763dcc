"""``radar-diffusion check-orientation``: which array mounting fits a recording with radar and LiDAR.

Exit status: 0 the configured mounting fits, 1 the mirror fits, 3 no clear verdict (a left/right
symmetric scene), 2 bad input.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from . import CliError
from .options import add_array_orientation

EXIT_MIRROR_FITS = 1
EXIT_NO_VERDICT = 3


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("recording", type=Path, help="a ColoRadar export run folder, a ROS 1 .bag or a ROS 2 bag")
    parser.add_argument(
        "--calib", type=Path, help="ColoRadar calib/ folder (default: <recording's folder>/calib, else packaged)"
    )
    add_array_orientation(parser, what="the configured radar (the one to confirm)")
    parser.add_argument("--frames", type=int, default=30, help="paired frames to score (default 30)")
    parser.add_argument("--stride", type=int, default=1, help="use every N-th paired frame (default 1)")
    parser.add_argument("--max-offset", type=float, default=0.05, help="radar-LiDAR pairing: max stamp offset in s")
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("check_orientation"),
        help="folder for the PNG and JSON (default ./check_orientation)",
    )
    parser.add_argument(
        "--no-heatmaps",
        action="store_true",
        help="do not compare with the run's own ColoRadar heatmaps (single_chip/heatmaps)",
    )


def run(args: argparse.Namespace) -> int:
    from ..eval.orientation_check import OrientationCheckError, save_orientation_figure
    from ..eval.orientation_run import check_recording

    try:
        result = check_recording(
            args.recording,
            args.calib,
            args.array_orientation,
            args.frames,
            args.stride,
            args.max_offset,
            heatmaps=not args.no_heatmaps,
            warn=lambda message: print(f"warning: {message}"),
        )
    except OrientationCheckError as exc:
        raise CliError(str(exc)) from None
    verdict = result.verdict
    args.out.mkdir(parents=True, exist_ok=True)
    figure = save_orientation_figure(
        args.out / "check_orientation.png",
        result.grid,
        result.shown,
        verdict,
        title=f"{args.recording.name}: one frame both ways",
    )
    (args.out / "check_orientation.json").write_text(
        json.dumps(_finite({"recording": str(args.recording), **verdict.to_dict()}), indent=2)
    )
    _print_report(args, verdict, figure)
    if verdict.best is None:
        return EXIT_NO_VERDICT
    return 0 if verdict.configured_fits else EXIT_MIRROR_FITS


def _finite(value):
    """NaN and infinities as null, so the report is strict JSON."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _print_report(args, verdict, figure: Path) -> None:
    print(f"{args.recording}: {verdict.frames} paired frames scored against the LiDAR BEV")
    print(f"{'mounting':<12} {'mean Chamfer (OS-CFAR to LiDAR)':>32} {'mean RAH-BEV correlation':>26}")
    for name, scores in verdict.scores.items():
        label = f"{name}{' *' if name == verdict.configured else ''}"
        print(f"{label:<12} {scores.mean_chamfer_m():>30.3f} m {scores.mean_correlation():>26.4f}")
    print("(* configured)")
    print(
        f"margin: Chamfer ratio {verdict.chamfer_ratio:.2f} (winner better in {verdict.chamfer_frame_share:.0%} of frames), "
        f"correlation +{verdict.correlation_margin:.4f} (in {verdict.correlation_frame_share:.0%} of frames)"
    )
    if verdict.heatmaps:
        hm = verdict.heatmaps
        values = ", ".join(f"{k} {v:.4f}" for k, v in hm["mean_correlation"].items())
        print(
            f"the run's own ColoRadar heatmaps ({hm['frames']} frames), intensity correlation with ours computed as "
            f"{values}: they follow the '{hm['best']}' convention"
        )
    if verdict.best is None:
        print(f"verdict: no clear verdict ({verdict.reason})")
    elif verdict.configured_fits:
        print(f"verdict: the configured mounting '{verdict.configured}' fits")
    else:
        print(
            f"verdict: '{verdict.best}' fits, not the configured '{verdict.configured}': set array_orientation: {verdict.best}"
        )
    print(f"figure: {figure}")
