"""``radar-diffusion check-orientation``: which array mounting fits a recording with radar and LiDAR.

Exit status: 0 the configured mounting fits, 1 the mirror fits, 3 no clear verdict (a left/right
symmetric scene), 2 bad input.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from . import CliError
from .options import add_array_orientation

EXIT_MIRROR_FITS = 1
EXIT_NO_VERDICT = 3


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("recording", type=Path, help="a ColoRadar export run folder, a ROS 1 .bag or a ROS 2 bag")
    parser.add_argument(
        "--calib", type=Path, help="ColoRadar calib/ folder (default: <recording's folder>/calib, else packaged)"
    )
    add_array_orientation(parser, what="the configured radar (the one to confirm)")
    parser.add_argument("--frames", type=int, default=30, help="paired frames to score (default 30)")
    parser.add_argument("--stride", type=int, default=1, help="use every N-th paired frame (default 1)")
    parser.add_argument("--max-offset", type=float, default=0.05, help="radar-LiDAR pairing: max stamp offset in s")
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("check_orientation"),
        help="folder for the PNG and JSON (default ./check_orientation)",
    )
    parser.add_argument(
        "--no-heatmaps",
        action="store_true",
        help="do not compare with the run's own ColoRadar heatmaps (single_chip/heatmaps)",
    )


def _paired_frames(recording, max_offset_s: float, counts: dict):
    from ..data.coloradar import LidarMessage, RadarMessage, pair_frames

    def counted(messages):
        for msg in messages:
            if isinstance(msg, RadarMessage):
                counts["radar"] += 1
            elif isinstance(msg, LidarMessage):
                counts["lidar"] += 1
            yield msg

    return pair_frames(counted(recording.messages()), max_offset_s)


def run(args: argparse.Namespace) -> int:
    from ..data.bev import BEVBuilder
    from ..data.coloradar import Calibration, RecordingError, open_recording
    from ..eval.orientation_check import HeatmapComparison, OrientationChecker, save_orientation_figure
    from ..radar.adc import RadarFrameError, samples_to_cube
    from ..radar.coloradar_heatmap import HeatmapError
    from ..radar.config import RadarConfigError

    if args.frames < 1 or args.stride < 1:
        raise CliError("--frames and --stride must be at least 1")
    try:
        calibration = Calibration.from_dir(args.calib) if args.calib else Calibration.for_root(args.recording.parent)
        recording = open_recording(args.recording, calibration)
    except RecordingError as exc:
        raise CliError(str(exc)) from None
    radar_config = calibration.radar.with_orientation(args.array_orientation)
    heatmaps = None if args.no_heatmaps else _open_heatmaps(args.recording)
    counts = {"radar": 0, "lidar": 0}
    checker = comparison = shown = None
    bev = BEVBuilder(lidar_to_radar=calibration.rig.lidar_to_radar)
    try:
        for i, pair in enumerate(_paired_frames(recording, args.max_offset, counts)):
            if i % args.stride:
                continue
            if checker is None:
                checker = OrientationChecker(radar_config.with_waveform(pair.radar.waveform), bev.grid)
                if heatmaps is not None:
                    comparison = HeatmapComparison(checker.config, heatmaps.config)
            target, lidar_points = bev(pair.lidar.points)
            cube = samples_to_cube(pair.radar.samples, pair.radar.waveform)
            views = checker.add_frame(cube, target, lidar_points)
            recorded = _heatmap_at(heatmaps, pair.radar.stamp_ns)
            if comparison is not None and recorded is not None:
                comparison.add_frame(cube, recorded)
            if shown is None or len(lidar_points) > len(shown.lidar_points):
                shown = views
            if checker.frames >= args.frames:
                break
    except (RecordingError, RadarFrameError, RadarConfigError, HeatmapError) as exc:
        raise CliError(f"{args.recording}: {exc}") from None
    for warning in recording.warnings:
        print(f"warning: {warning}")
    if counts["radar"] == 0:
        raise CliError(f"{args.recording}: no radar frames (dca1000_device/RadarCubeMsg or single_chip/adc_samples)")
    if counts["lidar"] == 0:
        raise CliError(f"{args.recording}: no LiDAR scans (sensor_msgs/PointCloud2 or lidar/pointclouds)")
    if checker is None:
        raise CliError(
            f"{args.recording}: none of its {counts['radar']} radar frames has a LiDAR scan within {args.max_offset} s"
        )
    verdict = checker.verdict()
    if comparison is not None:
        verdict.heatmaps = comparison.summary()
    args.out.mkdir(parents=True, exist_ok=True)
    figure = save_orientation_figure(
        args.out / "check_orientation.png",
        checker.grid,
        shown,
        verdict,
        title=f"{args.recording.name}: one frame both ways",
    )
    (args.out / "check_orientation.json").write_text(
        json.dumps(_finite({"recording": str(args.recording), **verdict.to_dict()}), indent=2)
    )
    _print_report(args, verdict, figure)
    if verdict.best is None:
        return EXIT_NO_VERDICT
    return 0 if verdict.configured_fits else EXIT_MIRROR_FITS


def _open_heatmaps(recording: Path):
    """The run folder's ColoRadar heatmaps, or None when it carries none (bags carry none here)."""
    from ..data.coloradar.heatmaps import HEATMAP_DIR, HeatmapReader
    from ..radar.coloradar_heatmap import HeatmapError

    if not (recording / HEATMAP_DIR / "data").is_dir():
        return None
    try:
        return HeatmapReader(recording)
    except HeatmapError as exc:
        raise CliError(f"{recording}: {exc}") from None


def _heatmap_at(heatmaps, stamp_ns: int, tolerance_ns: int = 5_000_000):
    """The recorded heatmap of the radar frame at ``stamp_ns`` (the same frame: within 5 ms), or None."""
    if heatmaps is None or not len(heatmaps):
        return None
    stamps = heatmaps.stamps_ns
    index = min(range(len(stamps)), key=lambda i: abs(stamps[i] - stamp_ns))
    if abs(stamps[index] - stamp_ns) > tolerance_ns:
        return None
    return heatmaps.heatmap(index)


def _finite(value):
    """NaN and infinities as null, so the report is strict JSON."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _print_report(args, verdict, figure: Path) -> None:
    print(f"{args.recording}: {verdict.frames} paired frames scored against the LiDAR BEV")
    print(f"{'mounting':<12} {'mean Chamfer (OS-CFAR to LiDAR)':>32} {'mean RAH-BEV correlation':>26}")
    for name, scores in verdict.scores.items():
        label = f"{name}{' *' if name == verdict.configured else ''}"
        print(f"{label:<12} {scores.mean_chamfer_m():>30.3f} m {scores.mean_correlation():>26.4f}")
    print("(* configured)")
    print(
        f"margin: Chamfer ratio {verdict.chamfer_ratio:.2f} (winner better in {verdict.chamfer_frame_share:.0%} of frames), "
        f"correlation +{verdict.correlation_margin:.4f} (in {verdict.correlation_frame_share:.0%} of frames)"
    )
    if verdict.heatmaps:
        hm = verdict.heatmaps
        values = ", ".join(f"{k} {v:.4f}" for k, v in hm["mean_correlation"].items())
        print(
            f"the run's own ColoRadar heatmaps ({hm['frames']} frames), intensity correlation with ours computed as "
            f"{values}: they follow the '{hm['best']}' convention"
        )
    if verdict.best is None:
        print(f"verdict: no clear verdict ({verdict.reason})")
    elif verdict.configured_fits:
        print(f"verdict: the configured mounting '{verdict.configured}' fits")
    else:
        print(
            f"verdict: '{verdict.best}' fits, not the configured '{verdict.configured}': set array_orientation: {verdict.best}"
        )
    print(f"figure: {figure}")
