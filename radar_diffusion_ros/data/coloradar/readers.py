"""Readers: a run as a stream of radar frames, LiDAR scans and poses in recording order.

Export run folders, ROS 1 bags and ROS 2 bags (folder with metadata.yaml, or a bare .mcap /
.db3). Readers never hold a whole run in memory. Frames of the wrong size are skipped with a
warning, missing topics or files raise :class:`RecordingError` naming them, and a bag that cannot
be read normally is read record by record up to the damage (:mod:`radar_diffusion_ros.data.bags`).
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...pointcloud2 import PointCloud2Error, read_points
from ...radar.adc import RadarFrameError, check_message_dimensions
from ...radar.config import RadarConfigError, Waveform
from .. import rosmsgs
from ..rosmsgs import GROUND_TRUTH_TOPIC, LIDAR_TOPIC, RADAR_CUBE_TOPIC
from .messages import (
    Calibration,
    LidarMessage,
    PoseMessage,
    RadarMessage,
    RecordingError,
    format_stamp,
    header_stamp_ns,
    read_timestamps,
)

log = logging.getLogger(__name__)


@dataclass
class Recording:
    """A readable run: streams its radar frames, LiDAR scans and poses in recording order."""

    path: Path
    calibration: Calibration
    warnings: list[str] = field(default_factory=list)

    def warn(self, message: str) -> None:
        self.warnings.append(message)
        log.warning("%s", message)

    def messages(self) -> Iterator[RadarMessage | LidarMessage | PoseMessage]:
        raise NotImplementedError

    def _check_radar(self, msg: RadarMessage, reference: list) -> bool:
        """Frames must match the first frame's waveform and their own dimensions."""
        expected = msg.waveform.num_samples_int16
        if msg.samples.size != expected:
            self.warn(
                f"{self.path}: radar frame {msg.index} (stamp {format_stamp(msg.stamp_ns)}) has {msg.samples.size} "
                f"samples, expected {expected} for its {msg.waveform.cube_shape} cube; skipped"
            )
            return False
        if not reference:
            reference.append(msg.waveform)
            if not self.calibration.radar.waveform.same_frame_layout(msg.waveform):
                self.warn(
                    f"{self.path}: the radar waveform in the recording differs from {self.calibration.radar.waveform.source}; "
                    "using the recording's"
                )
        elif not reference[0].same_frame_layout(msg.waveform):
            self.warn(f"{self.path}: radar frame {msg.index} changes the waveform ({msg.waveform.cube_shape}); skipped")
            return False
        return True


class ExportRecording(Recording):
    def __init__(self, path: str | Path, calibration: Calibration):
        super().__init__(Path(path), calibration)
        run = self.path
        if not run.is_dir():
            raise RecordingError(f"{run}: not a folder")
        self.radar_dir = run / "single_chip" / "adc_samples"
        self.lidar_dir = run / "lidar"
        for folder in (self.radar_dir / "data", self.lidar_dir / "pointclouds"):
            if not folder.is_dir():
                raise RecordingError(f"{folder}: missing (not a ColoRadar export run)")
        self.radar_stamps = read_timestamps(self.radar_dir / "timestamps.txt")
        self.lidar_stamps = read_timestamps(self.lidar_dir / "timestamps.txt")
        gt = run / "groundtruth"
        self.pose_stamps, self.poses = [], np.zeros((0, 7))
        if (gt / "groundtruth_poses.txt").exists():
            self.pose_stamps = read_timestamps(gt / "timestamps.txt")
            try:
                rows = [
                    line.split() for line in (gt / "groundtruth_poses.txt").read_text().splitlines() if line.strip()
                ]
                poses = np.array(rows, dtype=np.float64).reshape(-1, 7) if rows else np.zeros((0, 7))
            except ValueError:
                raise RecordingError(
                    f"{gt / 'groundtruth_poses.txt'}: expected 7 numbers per line (x y z qx qy qz qw)"
                ) from None
            if len(poses) != len(self.pose_stamps):
                self.warn(
                    f"{gt}: {len(poses)} poses but {len(self.pose_stamps)} timestamps; using the first {min(len(poses), len(self.pose_stamps))}"
                )
            n = min(len(poses), len(self.pose_stamps))
            self.pose_stamps, self.poses = self.pose_stamps[:n], poses[:n]
        else:
            self.warn(f"{gt / 'groundtruth_poses.txt'}: missing; no ground-truth poses")

    def messages(self):
        waveform = self.calibration.radar.waveform
        events = [(s, 0, i) for i, s in enumerate(self.radar_stamps)]
        events += [(s, 1, i) for i, s in enumerate(self.lidar_stamps)]
        events += [(s, 2, i) for i, s in enumerate(self.pose_stamps)]
        events.sort()
        reference: list = []
        for stamp, kind, i in events:
            if kind == 0:
                path = self.radar_dir / "data" / f"frame_{i}.bin"
                try:
                    samples = np.fromfile(path, dtype="<i2")
                except FileNotFoundError:
                    self.warn(f"{path}: missing (listed in timestamps.txt); skipped")
                    continue
                msg = RadarMessage(
                    stamp, samples.astype(np.int16, copy=False), waveform, self.calibration.rig.radar_frame, i
                )
                if self._check_radar(msg, reference):
                    yield msg
            elif kind == 1:
                path = self.lidar_dir / "pointclouds" / f"lidar_pointcloud_{i}.bin"
                try:
                    raw = np.fromfile(path, dtype="<f4")
                except FileNotFoundError:
                    self.warn(f"{path}: missing (listed in timestamps.txt); skipped")
                    continue
                if raw.size % 4:
                    self.warn(f"{path}: {raw.size} floats is not a multiple of 4 (x y z intensity); skipped")
                    continue
                yield LidarMessage(
                    stamp, raw.reshape(-1, 4).astype(np.float32, copy=False), self.calibration.rig.lidar_frame, i
                )
            else:
                row = self.poses[i]
                yield PoseMessage(stamp, row[:3].copy(), row[3:].copy())


class BagRecording(Recording):
    """A ROS 1 bag or a ROS 2 bag (folder with metadata.yaml, or a bare .mcap / .db3)."""

    def __init__(self, path: str | Path, calibration: Calibration):
        super().__init__(Path(path), calibration)
        if not self.path.exists():
            raise RecordingError(f"{self.path}: no such bag")

    def _source(self):
        """The bag as a :class:`~radar_diffusion_ros.data.bags.BagSource` (its damage reported as warnings here)."""
        from ..bags import BagError, BagSource

        try:
            return BagSource(
                self.path, warn=self.warn, typestore=rosmsgs.ros1_typestore() if self.path.is_file() else None
            )
        except BagError as exc:
            raise RecordingError(str(exc)) from None

    def _check_topics(self, topics: set[str]) -> None:
        for topic in (RADAR_CUBE_TOPIC, LIDAR_TOPIC):
            if topic not in topics:
                raise RecordingError(
                    f"{self.path}: topic {topic} not found (topics: {', '.join(sorted(topics)) or 'none'})"
                )
        if GROUND_TRUTH_TOPIC not in topics:
            self.warn(f"{self.path}: no {GROUND_TRUTH_TOPIC}; no ground-truth poses")

    def messages(self):
        counts = {RADAR_CUBE_TOPIC: 0, LIDAR_TOPIC: 0}
        reference: list = []
        with self._source() as source:
            if not source.salvaged:
                self._check_topics(set(source.topics))
            yield from self._decoded(source, counts, reference)

    def _decoded(self, source, counts: dict, reference: list):
        for topic, _, _, msg in source.messages((RADAR_CUBE_TOPIC, LIDAR_TOPIC, GROUND_TRUTH_TOPIC)):
            if topic == RADAR_CUBE_TOPIC:
                index = counts[topic]
                counts[topic] += 1
                try:
                    check_message_dimensions(msg)
                    waveform = Waveform.from_message(msg, source=f"{self.path} {topic}")
                except (RadarFrameError, RadarConfigError) as exc:
                    self.warn(f"{self.path}: radar frame {index} is unusable ({exc}); skipped")
                    continue
                out = RadarMessage(
                    header_stamp_ns(msg.header.stamp),
                    np.asarray(msg.samples, dtype=np.int16),
                    waveform,
                    msg.header.frame_id,
                    index,
                )
                if self._check_radar(out, reference):
                    yield out
            elif topic == LIDAR_TOPIC:
                index = counts[topic]
                counts[topic] += 1
                try:
                    points = read_points(msg, f"{self.path} {topic} message {index}", drop_invalid=True)
                except PointCloud2Error as exc:
                    self.warn(f"{exc}; skipped")
                    continue
                yield LidarMessage(header_stamp_ns(msg.header.stamp), points, msg.header.frame_id, index)
            elif topic == GROUND_TRUTH_TOPIC:
                p, q = msg.pose.pose.position, msg.pose.pose.orientation
                yield PoseMessage(
                    header_stamp_ns(msg.header.stamp), np.array([p.x, p.y, p.z]), np.array([q.x, q.y, q.z, q.w])
                )


def open_recording(path: str | Path, calibration: Calibration | None = None) -> Recording:
    """An export run folder, a ROS 1 ``.bag``, or a ROS 2 bag (folder, ``.mcap`` or ``.db3``)."""
    path = Path(path)
    if not path.exists():
        raise RecordingError(f"{path}: no such file or folder")
    calibration = calibration or Calibration.packaged()
    if path.is_dir():
        try:
            entries = {p.name for p in path.iterdir()}
        except OSError as exc:
            raise RecordingError(f"{path}: cannot list the folder ({exc.strerror})") from None
        if "single_chip" in entries or "lidar" in entries:
            return ExportRecording(path, calibration)
        if "metadata.yaml" in entries or any(name.endswith((".mcap", ".db3")) for name in entries):
            return BagRecording(path, calibration)
        raise RecordingError(
            f"{path}: neither a ColoRadar export run (single_chip/, lidar/) nor a ROS 2 bag (metadata.yaml)"
        )
    if path.suffix in (".bag", ".mcap", ".db3"):
        return BagRecording(path, calibration)
    raise RecordingError(f"{path}: unknown recording type (expected a folder, .bag, .mcap or .db3)")
