"""``radar-diffusion benchmark-sim``: simulator throughput (radar cube + LiDAR scan) and dataset frames/s."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--frames", type=int, default=20, help="timed frames per scene kind in one process (default 20)"
    )
    parser.add_argument(
        "--dataset-frames",
        type=int,
        default=0,
        help="also time the dataset fast path (simulate + RAH + BEV) on this many frames per scene kind (default 0: skip)",
    )
    parser.add_argument("--workers", type=int, default=2, help="worker processes for the dataset timing (default 2)")
    parser.add_argument("--out", type=Path, help="also write the table as Markdown here")


def run(args: argparse.Namespace) -> int:
    from ..sim.benchmark import simulator_benchmark

    text = simulator_benchmark(args.frames, args.dataset_frames, args.workers)
    print(text)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
    return 0
