"""Simulator throughput: one process, one radar cube + one LiDAR scan per scene kind, and the dataset fast path."""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from ..hardware import describe_cpu


def simulator_benchmark(frames: int = 20, dataset_frames: int = 0, workers: int = 2) -> str:
    """A Markdown table of radar-frame and LiDAR-scan times per scene kind (and the dataset path's frames/s)."""
    from ..data.frames import PrepareOptions
    from .scenes import SCENE_KINDS, make_scene
    from .sequence import SequenceParams, SequenceSimulator
    from .sources import SimulationPlan, simulate_dataset

    rows = []
    totals = {"radar": [], "lidar": [], "scatterers": []}
    for kind in SCENE_KINDS:
        sim = SequenceSimulator(make_scene(kind, 1), 1, params=SequenceParams(num_frames=frames + 1))
        sim.radar_frame(0)
        radar_ms, lidar_ms, counts = [], [], []
        for i in range(1, frames + 1):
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
    if dataset_frames > 0:
        out = Path(tempfile.mkdtemp(prefix="radar_diffusion_bench_"))
        try:
            plan = SimulationPlan(sequences_per_kind=1, frames_per_sequence=dataset_frames, seed=1, test_fraction=0.0)
            result = simulate_dataset(
                out / "dataset", plan, PrepareOptions(workers=workers, preview=False, progress=False)
            )
            made = sum(result.frames.values())
            lines += [
                "",
                f"Dataset fast path (simulate + RAH + Patchwork++ BEV + write), {workers} worker processes: {made} frames "
                f"in {result.seconds:.1f} s = {result.frames_per_s:.2f} frames/s; 10,000 frames would take "
                f"{10_000 / result.frames_per_s / 60:.0f} min",
            ]
        finally:
            shutil.rmtree(out, ignore_errors=True)
    return "\n".join(lines)


def simulated_frames(count: int, seed: int) -> list[np.ndarray]:
    """About ``count`` radar frames (int16 samples), the same share of every scene kind: benchmark input."""
    from .scenes import SCENE_KINDS, make_scene
    from .sequence import SequenceParams, SequenceSimulator

    frames = []
    per_scene = max(1, count // len(SCENE_KINDS))
    for k, kind in enumerate(SCENE_KINDS):
        sim = SequenceSimulator(make_scene(kind, seed + k), seed + k, params=SequenceParams(num_frames=per_scene))
        frames += [sim.radar_frame(i).samples for i in range(per_scene)]
    return frames
