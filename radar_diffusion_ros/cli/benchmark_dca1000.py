"""``radar-diffusion benchmark-dca1000``: the capture rate the bridge keeps up with on loopback without loss."""

from __future__ import annotations

import argparse
import functools

from . import CliError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--cfg", default="coloradar", help="'coloradar' (3x4x128x128, 786,432-byte frames) or a .cfg")
    parser.add_argument("--rates", default="10,30,60,100,150,200,300,400", help="frame rates to try, comma separated")
    parser.add_argument("--seconds", type=float, default=2.0, help="streaming time per rate")
    parser.add_argument("--reorder-window", type=int, default=64)
    parser.add_argument("--socket-buffer", type=int, default=8 * 1024 * 1024, help="requested SO_RCVBUF (bytes)")
    parser.add_argument("--seed", type=int, default=0)


def run(args: argparse.Namespace) -> int:
    from ..dca1000.capture_benchmark import CaptureBenchmarkError, CaptureBenchmarkSettings, run_capture_benchmark
    from .options import settings_from_args

    try:
        rates = tuple(float(r) for r in args.rates.split(",") if r.strip())
    except ValueError:
        raise CliError(f"--rates {args.rates!r}: expected numbers separated by commas") from None
    try:
        settings = settings_from_args(CaptureBenchmarkSettings, args, rates=rates)
        best = run_capture_benchmark(settings, functools.partial(print, flush=True))
    except CaptureBenchmarkError as exc:
        raise CliError(str(exc)) from None
    return 0 if best is not None else 1
