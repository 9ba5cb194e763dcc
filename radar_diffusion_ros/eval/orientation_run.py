"""The workflow of ``radar-diffusion check-orientation``: score a recording's paired frames both ways.

Pairs each radar frame with the LiDAR scan nearest in time, scores OS-CFAR points and the RAH
against the LiDAR BEV under both array mountings (:class:`~.orientation_check.OrientationChecker`)
and, where the run folder carries ColoRadar's own heatmaps, compares them with ours computed both
ways (:class:`~.orientation_check.HeatmapComparison`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..data.bev import BEVBuilder
from ..data.coloradar import Calibration, LidarMessage, RadarMessage, RecordingError, open_recording, pair_frames
from ..data.coloradar.heatmaps import HEATMAP_DIR, HeatmapReader
from ..radar.adc import RadarFrameError, samples_to_cube
from ..radar.coloradar_heatmap import HeatmapError
from ..radar.config import RadarConfigError
from .orientation_check import HeatmapComparison, OrientationChecker, OrientationCheckError, OrientationVerdict


@dataclass
class OrientationRun:
    verdict: OrientationVerdict
    grid: object  # the PolarGrid of the scores
    shown: object  # the views of the frame with the most LiDAR points (for the figure)


def check_recording(
    recording_path: Path,
    calib: Path | None = None,
    array_orientation: str | None = None,
    frames: int = 30,
    stride: int = 1,
    max_offset_s: float = 0.05,
    heatmaps: bool = True,
    warn=print,
) -> OrientationRun:
    """Score up to ``frames`` paired frames (every ``stride``-th) of the recording under both mountings.

    The recording's warnings (skipped frames, damage) go to ``warn`` before any verdict or error.
    """
    if frames < 1 or stride < 1:
        raise OrientationCheckError("--frames and --stride must be at least 1")
    try:
        calibration = Calibration.from_dir(calib) if calib else Calibration.for_root(recording_path.parent)
        recording = open_recording(recording_path, calibration)
    except RecordingError as exc:
        raise OrientationCheckError(str(exc)) from None
    radar_config = calibration.radar.with_orientation(array_orientation)
    reader = _open_heatmaps(recording_path) if heatmaps else None
    counts = {"radar": 0, "lidar": 0}
    checker = comparison = shown = None
    bev = BEVBuilder(lidar_to_radar=calibration.rig.lidar_to_radar)
    try:
        for i, pair in enumerate(pair_frames(_counted(recording.messages(), counts), max_offset_s)):
            if i % stride:
                continue
            if checker is None:
                checker = OrientationChecker(radar_config.with_waveform(pair.radar.waveform), bev.grid)
                if reader is not None:
                    comparison = HeatmapComparison(checker.config, reader.config)
            target, lidar_points = bev(pair.lidar.points)
            cube = samples_to_cube(pair.radar.samples, pair.radar.waveform)
            views = checker.add_frame(cube, target, lidar_points)
            recorded = _heatmap_at(reader, pair.radar.stamp_ns)
            if comparison is not None and recorded is not None:
                comparison.add_frame(cube, recorded)
            if shown is None or len(lidar_points) > len(shown.lidar_points):
                shown = views
            if checker.frames >= frames:
                break
    except (RecordingError, RadarFrameError, RadarConfigError, HeatmapError) as exc:
        raise OrientationCheckError(f"{recording_path}: {exc}") from None
    for warning in recording.warnings:
        warn(warning)
    _check_counts(recording_path, counts, checker is not None, max_offset_s)
    verdict = checker.verdict()
    if comparison is not None:
        verdict.heatmaps = comparison.summary()
    return OrientationRun(verdict, checker.grid, shown)


def _check_counts(recording_path: Path, counts: dict, paired: bool, max_offset_s: float) -> None:
    if counts["radar"] == 0:
        raise OrientationCheckError(
            f"{recording_path}: no radar frames (dca1000_device/RadarCubeMsg or single_chip/adc_samples)"
        )
    if counts["lidar"] == 0:
        raise OrientationCheckError(f"{recording_path}: no LiDAR scans (sensor_msgs/PointCloud2 or lidar/pointclouds)")
    if not paired:
        raise OrientationCheckError(
            f"{recording_path}: none of its {counts['radar']} radar frames has a LiDAR scan within {max_offset_s} s"
        )


def _counted(messages, counts: dict):
    for msg in messages:
        if isinstance(msg, RadarMessage):
            counts["radar"] += 1
        elif isinstance(msg, LidarMessage):
            counts["lidar"] += 1
        yield msg


def _open_heatmaps(recording: Path):
    """The run folder's ColoRadar heatmaps, or None when it carries none (bags carry none here)."""
    if not (recording / HEATMAP_DIR / "data").is_dir():
        return None
    try:
        return HeatmapReader(recording)
    except HeatmapError as exc:
        raise OrientationCheckError(f"{recording}: {exc}") from None


def _heatmap_at(heatmaps, stamp_ns: int, tolerance_ns: int = 5_000_000):
    """The recorded heatmap of the radar frame at ``stamp_ns`` (the same frame: within 5 ms), or None."""
    if heatmaps is None or not len(heatmaps):
        return None
    stamps = heatmaps.stamps_ns
    index = min(range(len(stamps)), key=lambda i: abs(stamps[i] - stamp_ns))
    if abs(stamps[index] - stamp_ns) > tolerance_ns:
        return None
    return heatmaps.heatmap(index)
