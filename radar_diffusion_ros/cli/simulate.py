"""``radar-diffusion simulate``: synthetic ColoRadar-like sequences as a dataset, bags or export folders."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import CliError
from .options import add_array_orientation, int_in
from .target_options import add_bev_target, bev_params

FORMATS = ("dataset", "rosbag1", "rosbag2", "export")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..sim.scenes import SCENE_KINDS

    parser.add_argument("--out", type=Path, required=True, help="output folder (a dataset, or a root of runs)")
    parser.add_argument(
        "--scenes",
        default=",".join(SCENE_KINDS),
        help=f"comma-separated scene kinds (default: all: {','.join(SCENE_KINDS)})",
    )
    parser.add_argument("--sequences", type=int, default=2, help="sequences per scene kind (default 2)")
    parser.add_argument(
        "--frames", type=int, default=200, help="radar frames per sequence (default 200, 20 s at 10 Hz)"
    )
    parser.add_argument("--seed", type=int, default=0, help="master seed: same seed, same data (default 0)")
    parser.add_argument(
        "--format",
        choices=FORMATS,
        default="dataset",
        help="dataset: simulate straight into a prepared dataset (fast path, no bags); rosbag1 / rosbag2 / export: "
        "ColoRadar recordings (then run 'radar-diffusion prepare' on --out)",
    )
    parser.add_argument(
        "--storage", choices=("mcap", "sqlite3"), default="mcap", help="ROS 2 bag storage (default mcap)"
    )
    parser.add_argument(
        "--test-fraction", type=float, default=0.2, help="share of each scene's sequences in the test split"
    )
    parser.add_argument(
        "--splits",
        default="train,test",
        help="splits to simulate (default train,test); 'test' alone gives the same test sequences as the full "
        "dataset, e.g. to re-evaluate a model",
    )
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
        help="splits that keep raw ADC for OS-CFAR (dataset format)",
    )
    parser.add_argument("--adc-stride", type=int, default=10, help="keep the ADC of every N-th frame (default 10)")
    parser.add_argument("--max-offset", type=float, default=0.05, help="radar-LiDAR pairing: max stamp offset in s")
    parser.add_argument(
        "--heatmaps",
        action="store_true",
        help="export format: also write ColoRadar's own heatmaps of every radar frame (single_chip/heatmaps/)",
    )
    parser.add_argument("--no-preview", action="store_true", help="do not write preview.png")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_bev_target(parser)
    add_array_orientation(parser, what="the simulated rig")


def run(args: argparse.Namespace) -> int:
    from ..data.frames import PrepareError, PrepareOptions
    from ..sim.sources import SimulationPlan, simulate_dataset, simulate_recordings

    kinds = tuple(k.strip() for k in args.scenes.split(",") if k.strip())
    try:
        plan = SimulationPlan(
            kinds=kinds,
            sequences_per_kind=args.sequences,
            frames_per_sequence=args.frames,
            seed=args.seed,
            test_fraction=args.test_fraction,
            array_orientation=args.array_orientation,
            splits=tuple(k.strip() for k in args.splits.split(",") if k.strip()),
        )
        options = PrepareOptions(
            workers=args.workers,
            store_adc=args.store_adc,
            adc_stride=args.adc_stride,
            max_pair_offset_s=args.max_offset,
            progress=not args.quiet,
            preview=not args.no_preview,
            bev_params=bev_params(args),
        )
    except PrepareError as exc:
        raise CliError(str(exc)) from None
    if args.heatmaps and args.format != "export":
        raise CliError(f"--heatmaps needs --format export (got {args.format})")
    if args.out.exists() and any(args.out.iterdir()):
        raise CliError(f"{args.out}: exists and is not empty")
    try:
        if args.format == "dataset":
            result = simulate_dataset(args.out, plan, options)
            print(
                f"dataset {args.out}: {result.frames['train']} train + {result.frames['test']} test frames from "
                f"{len(plan.sequences())} sequences in {result.seconds:.1f} s "
                f"({result.frames_per_s:.2f} frames/s)"
            )
            if result.preview:
                print(f"preview: {result.preview}")
        else:
            try:
                result = simulate_recordings(
                    args.out, plan, args.format, options, storage=args.storage, heatmaps=args.heatmaps
                )
            except KeyboardInterrupt:
                print(f"{args.out / 'simulation.json'} records the radar frames each recording holds", file=sys.stderr)
                raise
            print(
                f"{args.format} recordings in {args.out}: {result['sequences']} sequences, {result['frames']} radar frames "
                f"in {result['seconds']:.1f} s; prepare with: radar-diffusion prepare {args.out} --out <dataset>"
            )
    except PrepareError as exc:
        raise CliError(str(exc)) from None
    return 0
