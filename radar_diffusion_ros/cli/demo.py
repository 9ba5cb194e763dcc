"""``radar-diffusion demo``: the main job on this machine.

Parses the options into :class:`~radar_diffusion_ros.ros.demo.DemoSettings`; what the demo does and
when it fails is described in :mod:`radar_diffusion_ros.ros.demo`. ``--frontend-only`` runs just the
RAH and OS-CFAR on one frame, without ROS.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from . import CliError
from .options import settings_from_args


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("out/demo"), help="output directory")
    parser.add_argument("--scene", default="hallway", help="scene kind (hallway, lab, classroom, mine, outdoor)")
    parser.add_argument("--frames", type=int, default=50, help="frames to stream (default 50, 5 s at 10 Hz)")
    parser.add_argument("--rate", type=float, default=10.0, help="frame rate in Hz (default 10)")
    parser.add_argument("--seed", type=int, default=21)
    parser.add_argument("--frontend-only", action="store_true", help="RAH and OS-CFAR of one simulated frame, no node")


def run(args: argparse.Namespace) -> int:
    if args.frontend_only:
        from ..ros.demo import frontend_demo

        print(frontend_demo(args.out, args.scene, args.seed))
        return 0
    from ..ros.demo import DemoError, DemoSettings, run_demo

    try:
        ok = run_demo(settings_from_args(DemoSettings, args), log=_log)
    except DemoError as exc:
        raise CliError(str(exc)) from None
    return 0 if ok else 1


def _log(message: str) -> None:
    print(message, flush=True)
