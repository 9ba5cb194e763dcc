"""``radar-diffusion demo``: the main job on this machine.

Simulates a hallway frame (two walls of point scatterers), builds its RAH and the OS-CFAR cloud,
prints a summary and writes a PNG.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("out/demo"), help="output directory")
    parser.add_argument("--seed", type=int, default=0)


def hallway_scatterers(rng: np.random.Generator, half_width_m: float = 1.6, length_m: float = 15.0):
    """Points along two parallel walls at y = +-half_width, with a few clutter points."""
    x = np.arange(0.8, length_m, 0.05)
    xs = np.concatenate([x, x])
    ys = np.concatenate([np.full_like(x, half_width_m), np.full_like(x, -half_width_m)])
    xs += rng.normal(scale=0.01, size=xs.size)
    ranges = np.hypot(xs, ys)
    azimuths = np.arctan2(ys, xs)
    incidence = np.abs(np.cos(np.pi / 2 - np.abs(azimuths)))  # walls seen at grazing angles far away
    amplitudes = (
        3.0 * (0.2 + incidence) / ranges * rng.lognormal(0, 0.5, xs.size) * np.exp(2j * np.pi * rng.random(xs.size))
    )
    return ranges, azimuths, amplitudes, np.stack([xs, ys], axis=1)


def run(args: argparse.Namespace) -> int:
    from ..data.point_targets import point_scatterer_cube
    from ..eval.figures import save_rah_figure
    from ..grid import PolarGrid
    from ..radar.adc import cube_to_samples, samples_to_cube
    from ..radar.cfar import OSCFARDetector
    from ..radar.config import RadarConfig
    from ..radar.rah import RAHBuilder

    rng = np.random.default_rng(args.seed)
    config = RadarConfig.coloradar()
    grid = PolarGrid()
    ranges, azimuths, amplitudes, walls = hallway_scatterers(rng)
    cube = point_scatterer_cube(config, ranges, azimuths, amplitudes * 60, noise_std=6.0, rng=rng)
    samples = cube_to_samples(cube)  # int16 as a RadarCubeMsg carries it
    builder = RAHBuilder(config, grid)
    detector = OSCFARDetector(builder)
    start = time.perf_counter()
    decoded = samples_to_cube(samples, config.waveform)
    rah = builder(decoded)
    rah_ms = (time.perf_counter() - start) * 1e3
    points = detector.detect(decoded)
    args.out.mkdir(parents=True, exist_ok=True)
    np.save(args.out / "rah.npy", rah)
    np.save(args.out / "cfar_points.npy", points)
    png = save_rah_figure(args.out / "demo.png", rah, grid, points, title="simulated hallway: RAH and OS-CFAR")
    rows, cols, inside = grid.xy_to_pixels(walls[:, 0], walls[:, 1])
    wall_mean = float(rah[rows[inside], cols[inside]].mean())
    print(
        f"RAH {rah.shape} in {rah_ms:.1f} ms; mean value on the walls {wall_mean:.2f} vs {float(rah.mean()):.2f} overall"
    )
    print(f"OS-CFAR: {len(points)} points")
    print(f"figure: {png}")
    return 0
