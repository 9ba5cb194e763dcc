"""``radar-diffusion soak``: many frames through the running node at its maximum rate.

Parses the options into :class:`~radar_diffusion_ros.ros.soak.SoakSettings`; what is measured is
described in :mod:`radar_diffusion_ros.ros.soak`.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from . import CliError
from .options import settings_from_args


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", type=int, default=10_000, help="valid frames to push through (default 10000)")
    parser.add_argument("--warmup", type=int, default=200, help="frames before the memory baseline (default 200)")
    parser.add_argument(
        "--bad-every", type=int, default=500, help="also send a malformed frame every N frames (0: never)"
    )
    parser.add_argument(
        "--timeout", type=float, default=10.0, help="seconds to wait for a cloud before counting a loss"
    )
    parser.add_argument("--model", type=Path, help="model (default: the packaged one)")
    parser.add_argument("--out", type=Path, default=Path("out/soak"))
    parser.add_argument("--seed", type=int, default=3)


def run(args: argparse.Namespace) -> int:
    from ..ros.soak import SoakError, SoakSettings, run_soak

    try:
        report, ok = run_soak(settings_from_args(SoakSettings, args), log=lambda m: print(m, flush=True))
    except SoakError as exc:
        raise CliError(str(exc)) from None
    print(json.dumps(report, indent=2))
    print("soak: PASS" if ok else "soak: FAIL (crash, lost frames or memory growth above 20 MB)")
    return 0 if ok else 1
