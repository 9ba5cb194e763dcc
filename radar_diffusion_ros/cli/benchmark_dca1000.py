"""``radar-diffusion benchmark-dca1000``: the capture rate the bridge keeps up with on loopback without loss."""

from __future__ import annotations

import argparse
import functools

from . import CliError
from .options import add_field_options, settings_from_args


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..dca1000.capture_benchmark import CaptureBenchmarkSettings

    parser.add_argument("--cfg", default="coloradar", help="'coloradar' (3x4x128x128, 786,432-byte frames) or a .cfg")
    parser.add_argument("--rates", default="10,30,60,100,150,200,300,400", help="frame rates to try, comma separated")
    add_field_options(
        parser,
        CaptureBenchmarkSettings,
        {
            "seconds": "streaming time per rate",
            "reorder_window": "packets the bridge's reorder buffer holds",
            "socket_buffer": "requested SO_RCVBUF (bytes)",
            "seed": "seed of the random frames",
        },
    )


def run(args: argparse.Namespace) -> int:
    from ..dca1000.capture_benchmark import CaptureBenchmarkError, CaptureBenchmarkSettings, run_capture_benchmark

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
