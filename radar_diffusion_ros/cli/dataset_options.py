"""The options that the dataset makers (simulate, prepare) share, and the PrepareOptions they build.

Kept apart from cli/options.py: that module is imported by ``process`` at run time, and the BEV
builder behind ``--bev-target`` belongs to dataset making (its ground removal needs pypatchworkpp).
"""

import argparse

from .options import int_in

BEV_TARGETS = ("obstacles", "paper")


def add_frame_options(parser: argparse.ArgumentParser) -> None:
    """How frames become dataset rows: workers, ADC kept, radar-LiDAR pairing, preview, progress, BEV target."""
    parser.add_argument(
        "--workers",
        type=int_in(1, what="a worker count"),
        default=2,
        help="worker processes, one sequence each at a time (default 2)",
    )
    parser.add_argument(
        "--store-adc",
        choices=("none", "test", "all"),
        default="all",
        help="splits that keep raw ADC (786 KB a frame) for OS-CFAR (default all)",
    )
    parser.add_argument(
        "--adc-stride", type=int, default=10, help="keep the ADC of every N-th frame of those splits (default 10)"
    )
    parser.add_argument(
        "--max-offset",
        dest="max_pair_offset_s",
        type=float,
        default=0.05,
        help="max radar-LiDAR stamp offset in s (default 0.05)",
    )
    parser.add_argument("--no-preview", action="store_true", help="do not write preview.png")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument(
        "--bev-target",
        choices=BEV_TARGETS,
        default="obstacles",
        help="LiDAR BEV target: obstacles (default: floor and ceiling removed, and only returns from 0.5 m above "
        "the floor to 1 m above the radar: no lawn, low vegetation or tree canopy) or paper (floor and ceiling "
        "removed, everything else within +-20 deg elevation, as the paper)",
    )


def prepare_options(args: argparse.Namespace, **settings):
    """``data.frames.PrepareOptions`` from ``add_frame_options``' options and the command's own ``settings``."""
    from ..data.bev import BEVParams
    from ..data.frames import PrepareOptions

    return PrepareOptions(
        workers=args.workers,
        store_adc=args.store_adc,
        adc_stride=args.adc_stride,
        max_pair_offset_s=args.max_pair_offset_s,
        progress=not args.quiet,
        preview=not args.no_preview,
        bev_params=BEVParams.paper() if args.bev_target == "paper" else BEVParams(),
        **settings,
    )
