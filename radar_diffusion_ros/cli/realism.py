"""``radar-diffusion realism``: OS-CFAR on a simulated split next to the paper's OS-CFAR column."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from . import CliError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "dataset", type=Path, help="a prepared dataset whose split keeps ADC (radar-diffusion simulate)"
    )
    parser.add_argument("--split", default="test", choices=("train", "test"))
    parser.add_argument("--max-frames-per-scene", type=int, help="evaluate at most this many frames per scene")
    parser.add_argument("--cfar-params", type=Path, help="JSON of OSCFARParams (default: the reference's)")
    parser.add_argument("--out", type=Path, help="report folder (default: <dataset>/realism)")
    parser.add_argument("--quiet", action="store_true")


def run(args: argparse.Namespace) -> int:
    from ..data.dataset import DatasetError
    from ..eval.realism import RealismError, realism_report
    from ..radar.cfar import CFARParamsError, OSCFARParams

    try:
        params = OSCFARParams(**json.loads(args.cfar_params.read_text())) if args.cfar_params else None
    except (OSError, ValueError, TypeError, CFARParamsError) as exc:
        raise CliError(f"{args.cfar_params}: {exc}") from None
    out = args.out or args.dataset / "realism"
    try:
        report = realism_report(
            args.dataset, out, args.split, args.max_frames_per_scene, params, progress=not args.quiet
        )
    except (DatasetError, RealismError) as exc:
        raise CliError(str(exc)) from None
    print((out / "realism.md").read_text())
    print(f"written: {', '.join(report['paths'].values())}")
    return 0
