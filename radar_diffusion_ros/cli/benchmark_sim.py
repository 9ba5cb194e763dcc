"""``radar-diffusion benchmark-sim``: simulator throughput (radar cube + LiDAR scan) and dataset frames/s."""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from ..hardware import describe_cpu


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
    from ..data.prepare import PrepareOptions, SimulationPlan, simulate_dataset
    from ..data.scenes import SCENE_KINDS, make_scene
    from ..data.simulator import SequenceParams, SequenceSimulator

    rows = []
    totals = {"radar": [], "lidar": [], "scatterers": []}
    for kind in SCENE_KINDS:
        sim = SequenceSimulator(make_scene(kind, 1), 1, params=SequenceParams(num_frames=args.frames + 1))
        sim.radar_frame(0)
        radar_ms, lidar_ms, counts = [], [], []
        for i in range(1, args.frames + 1):
            start = time.perf_counter()
            frame = sim.radar_frame(i)
            middle = time.perf_counter()
            sim.lidar_scan(min(i, len(sim.lidar_times_s) - 1))
            end = time.perf_counter()
            radar_ms.append(1e3 * (middle - start))
            lidar_ms.append(1e3 * (end - middle))
            counts.append(frame.num_scatterers)
        totals["radar"] += radar_ms
        totals["lidar"] += lidar_ms
        totals["scatterers"] += counts
        full = np.add(radar_ms, lidar_ms)
        rows.append(
            f"| {kind} | {np.median(counts):.0f} | {np.median(radar_ms):.1f} | {np.median(lidar_ms):.1f} | {np.median(full):.1f} | {1e3 / np.mean(full):.1f} |"
        )
    full = np.add(totals["radar"], totals["lidar"])
    lines = [
        f"Simulator, one process: ColoRadar frame (3 TX x 4 RX x 128 chirps x 128 samples, int16) + OS1-64 scan (65,536 rays), "
        f"{describe_cpu()}, load average {os.getloadavg()[0]:.2f} at start",
        "",
        "| scene | scatterers | radar frame (ms, p50) | LiDAR scan (ms, p50) | both (ms, p50) | frames/s (mean) |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
        *rows,
        f"| all | {np.median(totals['scatterers']):.0f} | {np.median(totals['radar']):.1f} | {np.median(totals['lidar']):.1f} | {np.median(full):.1f} | {1e3 / np.mean(full):.1f} |",
    ]
    if args.dataset_frames > 0:
        out = Path(tempfile.mkdtemp(prefix="radar_diffusion_bench_"))
        try:
            plan = SimulationPlan(
                sequences_per_kind=1, frames_per_sequence=args.dataset_frames, seed=1, test_fraction=0.0
            )
            result = simulate_dataset(
                out / "dataset", plan, PrepareOptions(workers=args.workers, preview=False, progress=False)
            )
            frames = sum(result.frames.values())
            lines += [
                "",
                f"Dataset fast path (simulate + RAH + Patchwork++ BEV + write), {args.workers} worker processes: {frames} frames "
                f"in {result.seconds:.1f} s = {result.frames_per_s:.2f} frames/s; 10,000 frames would take "
                f"{10_000 / result.frames_per_s / 60:.0f} min",
            ]
        finally:
            shutil.rmtree(out, ignore_errors=True)
    text = "\n".join(lines)
    print(text)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
    return 0
