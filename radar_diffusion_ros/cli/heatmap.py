"""``radar-diffusion heatmap``: one ADC frame -> RAH (.npy), PNG (polar and bird's-eye), OS-CFAR points."""

from __future__ import annotations

import argparse
from pathlib import Path

from . import CliError
from .options import add_array_orientation, add_coupling, coupling_choice


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "frame", type=Path, help="ColoRadar frame_N.bin (raw int16 samples) or a .npy cube / sample array"
    )
    parser.add_argument("--out", type=Path, default=Path("."), help="output directory (default: current)")
    parser.add_argument(
        "--waveform", type=Path, help="ColoRadar waveform_cfg.txt or TI .cfg (default: packaged ColoRadar)"
    )
    parser.add_argument("--antenna", type=Path, help="antenna_cfg.txt (default: packaged ColoRadar AWR1843BOOST)")
    add_coupling(parser)
    parser.add_argument("--cfar", action="store_true", help="also write the OS-CFAR point cloud (.npy and .csv)")
    parser.add_argument(
        "--angle-fft-size", type=int, default=0, help="0: exact beam on the grid (default); 32: reference"
    )
    parser.add_argument("--range-bins", type=int, default=128, help="grid rows (default 128)")
    parser.add_argument("--azimuth-bins", type=int, default=128, help="grid columns (default 128)")
    parser.add_argument("--max-range", type=float, default=16.0, help="grid max range in metres (default 16)")
    add_array_orientation(parser)


def run(args: argparse.Namespace) -> int:
    from ..eval.heatmap_run import HeatmapError, HeatmapSettings, write_heatmap
    from .options import settings_from_args

    try:
        result = write_heatmap(settings_from_args(HeatmapSettings, args, coupling=coupling_choice(args)))
    except HeatmapError as exc:
        raise CliError(str(exc)) from None
    print(f"RAH {result.rah_shape} -> {result.paths['rah']}, figure {result.paths['figure']}")
    if result.cfar_points is not None:
        print(f"OS-CFAR: {result.cfar_points} points -> {result.paths['cfar']}")
    return 0
