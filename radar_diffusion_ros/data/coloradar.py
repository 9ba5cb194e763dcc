"""ColoRadar recordings: ROS 1 bags, ROS 2 bags (mcap or sqlite3) and export folders, read and written.

Topics (ColoRadar's): ``/dca_node/data_cube`` (``dca1000_device/RadarCubeMsg``),
``/os1_cloud_node/points`` (``sensor_msgs/PointCloud2``), ``/lidar_ground_truth``
(``nav_msgs/Odometry``, pose of the base frame in the world) and ``/tf``. Export folder of one
run (``<date>_<scene>_runN``)::

    single_chip/adc_samples/data/frame_<i>.bin     raw int16 RadarCubeMsg.samples
    single_chip/adc_samples/timestamps.txt         seconds, one per line
    lidar/pointclouds/lidar_pointcloud_<i>.bin     float32 x y z intensity
    lidar/timestamps.txt
    groundtruth/groundtruth_poses.txt              x y z qx qy qz qw (base in world)
    groundtruth/timestamps.txt

with the calibration in ``<root>/calib/`` (``single_chip/*.txt``, ``transforms/*.txt``).
Stamps are integer nanoseconds throughout, so that round trips are exact.

Readers stream messages in recording order and never hold a whole run in memory. Damaged input
is reported and the valid part kept: a truncated ROS 1 bag or MCAP file (no index or footer) is
scanned record by record up to the damage, frames of the wrong size are skipped with a warning,
and missing topics or files raise :class:`RecordingError` naming them.
"""

from __future__ import annotations

import bz2
import logging
import re
import shutil
import sqlite3
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path

import numpy as np

from .. import resources
from ..geometry import RigidTransform, SensorRig, TransformError
from ..radar.adc import RadarFrameError, check_message_dimensions
from ..radar.config import AntennaLayout, CouplingCalibration, RadarConfig, RadarConfigError, Waveform
from . import rosmsgs
from .rosmsgs import GROUND_TRUTH_TOPIC, LIDAR_TOPIC, RADAR_CUBE_TOPIC, TF_TOPIC

log = logging.getLogger(__name__)

WORLD_FRAME = "world"


class RecordingError(ValueError):
    """A recording that cannot be read; the message names the file or topic."""


# Messages ------------------------------------------------------------------------------------


@dataclass
class RadarMessage:
    stamp_ns: int
    samples: np.ndarray  # int16, interleaved I/Q [tx][rx][chirp][sample]
    waveform: Waveform
    frame_id: str = ""
    index: int = 0


@dataclass
class LidarMessage:
    stamp_ns: int
    points: np.ndarray  # (N, 4) float32 x y z intensity, LiDAR frame
    frame_id: str = ""
    index: int = 0


@dataclass
class PoseMessage:
    stamp_ns: int
    position: np.ndarray  # (3,) base in world
    quaternion: np.ndarray  # (4,) x y z w


@dataclass
class Calibration:
    """Everything needed to interpret a run: radar configuration and sensor rig."""

    radar: RadarConfig
    rig: SensorRig
    source: str = "packaged ColoRadar calibration"

    @classmethod
    def packaged(cls) -> Calibration:
        return cls(RadarConfig.coloradar(), SensorRig.coloradar())

    @classmethod
    def from_dir(cls, calib_dir: str | Path) -> Calibration:
        """A ColoRadar ``calib/`` folder (``single_chip/`` and ``transforms/``)."""
        calib_dir = Path(calib_dir)
        if not calib_dir.is_dir():
            raise RecordingError(f"{calib_dir}: calibration folder not found")
        single = calib_dir / "single_chip"
        try:
            waveform = Waveform.from_coloradar_file(single / "waveform_cfg.txt")
            antenna = AntennaLayout.from_coloradar_file(single / "antenna_cfg.txt")
            coupling_path = single / "coupling_calib.txt"
            coupling = CouplingCalibration.from_coloradar_file(coupling_path) if coupling_path.exists() else None
            if coupling is None:
                log.warning("%s: no coupling_calib.txt, antenna coupling will not be removed", single)
            radar = RadarConfig(waveform=waveform, antenna=antenna, coupling=coupling)
            rig = SensorRig.from_calib_dir(calib_dir / "transforms")
        except (RadarConfigError, TransformError) as exc:
            raise RecordingError(f"calibration: {exc}") from None
        return cls(radar, rig, str(calib_dir))

    @classmethod
    def for_root(cls, root: str | Path) -> Calibration:
        """``<root>/calib`` when it exists, else the packaged ColoRadar calibration (with a warning)."""
        calib = Path(root) / "calib"
        if calib.is_dir():
            return cls.from_dir(calib)
        log.warning("%s has no calib/ folder; using the packaged ColoRadar calibration", root)
        return cls.packaged()


def write_calibration(root: str | Path, calibration: Calibration | None = None) -> Path:
    """Write ``<root>/calib`` (the packaged ColoRadar files, or the transforms of ``calibration``)."""
    from ..geometry import save_coloradar_transform

    calib = Path(root) / "calib"
    (calib / "single_chip").mkdir(parents=True, exist_ok=True)
    (calib / "transforms").mkdir(parents=True, exist_ok=True)
    for name in ("waveform_cfg.txt", "antenna_cfg.txt", "coupling_calib.txt", "heatmap_cfg.txt"):
        shutil.copyfile(resources.COLORADAR_SINGLE_CHIP_DIR / name, calib / "single_chip" / name)
    for path in sorted(resources.COLORADAR_TRANSFORMS_DIR.glob("*.txt")):
        shutil.copyfile(path, calib / "transforms" / path.name)
    if calibration is not None:
        save_coloradar_transform(calib / "transforms" / "base_to_single_chip.txt", calibration.rig.base_to_radar)
        save_coloradar_transform(calib / "transforms" / "base_to_lidar.txt", calibration.rig.base_to_lidar)
    return calib


# Time ----------------------------------------------------------------------------------------


def format_stamp(stamp_ns: int) -> str:
    stamp_ns = int(stamp_ns)
    return f"{stamp_ns // 1_000_000_000}.{stamp_ns % 1_000_000_000:09d}"


def parse_stamp(text: str, source: str = "") -> int:
    """Seconds as text -> integer nanoseconds, exactly (no float rounding)."""
    token = text.strip()
    match = re.fullmatch(r"(\d+)(?:\.(\d*))?(?:[eE][+-]?\d+)?", token)
    if not match or "e" in token.lower():
        try:
            return int(round(float(token) * 1e9))
        except ValueError:
            raise RecordingError(f"{source}: not a timestamp: {token!r}") from None
    whole, frac = match.group(1), (match.group(2) or "")
    frac = (frac + "000000000")[:9]
    return int(whole) * 1_000_000_000 + int(frac)


def read_timestamps(path: Path) -> list[int]:
    try:
        lines = path.read_text(encoding="utf-8").split()
    except FileNotFoundError:
        raise RecordingError(f"{path}: timestamps file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise RecordingError(f"{path}: cannot read ({exc})") from None
    return [parse_stamp(line, f"{path} line {i + 1}") for i, line in enumerate(lines)]


def _split_ns(stamp_ns: int) -> tuple[int, int]:
    return int(stamp_ns) // 1_000_000_000, int(stamp_ns) % 1_000_000_000


def _stamp_ns(stamp) -> int:
    sec = getattr(stamp, "sec", None)
    if sec is None:
        sec = getattr(stamp, "secs", 0)
    nsec = getattr(stamp, "nanosec", None)
    if nsec is None:
        nsec = getattr(stamp, "nsec", getattr(stamp, "nsecs", 0))
    return int(sec) * 1_000_000_000 + int(nsec)


# PointCloud2 ---------------------------------------------------------------------------------

_POINTFIELD_DTYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}


def cloud_to_points(msg, source: str = "PointCloud2") -> np.ndarray:
    """``(N, 4)`` float32 x y z intensity of any PointCloud2 layout (missing intensity: 0).

    Points with a non-finite coordinate or exactly at the origin (no return) are dropped.
    """
    fields = {f.name: f for f in msg.fields}
    for name in ("x", "y", "z"):
        if name not in fields:
            raise RecordingError(f"{source}: PointCloud2 has no field {name!r} (fields: {sorted(fields)})")
    endian = ">" if msg.is_bigendian else "<"
    names, formats, offsets = [], [], []
    for name in ("x", "y", "z", "intensity"):
        f = fields.get(name)
        if f is None:
            continue
        if f.datatype not in _POINTFIELD_DTYPES:
            raise RecordingError(f"{source}: field {name!r} has unknown datatype {f.datatype}")
        names.append(name)
        formats.append(endian + _POINTFIELD_DTYPES[f.datatype])
        offsets.append(int(f.offset))
    step = int(msg.point_step)
    width, height = int(msg.width), int(msg.height)
    data = np.asarray(msg.data, dtype=np.uint8)
    row_step = int(msg.row_step) if int(msg.row_step) else step * width
    if step <= 0 or any(o + np.dtype(fm).itemsize > step for o, fm in zip(offsets, formats)):
        raise RecordingError(f"{source}: point_step {step} does not hold the fields")
    if data.size < row_step * (height - 1) + step * width:
        raise RecordingError(
            f"{source}: data has {data.size} bytes, fewer than {height} rows x {width} points x {step} bytes"
        )
    dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": step})
    rows = []
    for r in range(height):
        chunk = data[r * row_step : r * row_step + step * width]
        rows.append(np.frombuffer(chunk.tobytes(), dtype=dtype, count=width))
    structured = np.concatenate(rows) if rows else np.zeros(0, dtype=dtype)
    out = np.zeros((structured.size, 4), dtype=np.float32)
    for i, name in enumerate(("x", "y", "z")):
        out[:, i] = structured[name]
    if "intensity" in names:
        out[:, 3] = structured["intensity"]
    keep = np.all(np.isfinite(out[:, :3]), axis=1) & np.any(out[:, :3] != 0, axis=1)
    return out[keep]


def _pointcloud2(typestore, stamp_ns: int, frame_id: str, points: np.ndarray, seq: int | None):
    types = typestore.types
    PointField = types["sensor_msgs/msg/PointField"]
    points = np.ascontiguousarray(np.asarray(points, dtype=np.float32).reshape(-1, 4))
    fields = [PointField(name=n, offset=4 * i, datatype=7, count=1) for i, n in enumerate(("x", "y", "z", "intensity"))]
    return types[rosmsgs.POINT_CLOUD2_MSG](
        header=_header(typestore, stamp_ns, frame_id, seq),
        height=1,
        width=points.shape[0],
        fields=fields,
        is_bigendian=False,
        point_step=16,
        row_step=16 * points.shape[0],
        data=points.view(np.uint8).reshape(-1),
        is_dense=True,
    )


def _header(typestore, stamp_ns: int, frame_id: str, seq: int | None):
    types = typestore.types
    sec, nsec = _split_ns(stamp_ns)
    stamp = types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)
    header_type = types["std_msgs/msg/Header"]
    if "seq" in header_type.__dataclass_fields__:
        return header_type(seq=int(seq or 0), stamp=stamp, frame_id=frame_id)
    return header_type(stamp=stamp, frame_id=frame_id)


def _radar_cube(typestore, stamp_ns: int, frame_id: str, samples: np.ndarray, waveform: Waveform, seq: int | None):
    tx_order = waveform.tx_order or tuple(range(waveform.num_tx))
    return typestore.types[rosmsgs.RADAR_CUBE_MSG](
        header=_header(typestore, stamp_ns, frame_id, seq),
        num_rx=waveform.num_rx,
        num_tx=waveform.num_tx,
        tx_order=np.asarray(tx_order, dtype=np.int8),
        num_adc_samples_per_chirp=waveform.num_adc_samples_per_chirp,
        num_chirps_per_frame=waveform.num_chirps_per_frame,
        adc_sample_frequency=int(round(waveform.adc_sample_frequency_hz)),
        start_frequency=float(waveform.start_frequency_hz),
        idle_time=float(waveform.idle_time_s),
        adc_start_time=float(waveform.adc_start_time_s),
        ramp_end_time=float(waveform.ramp_end_time_s),
        frequency_slope=float(waveform.frequency_slope_hz_per_s),
        samples=np.ascontiguousarray(samples, dtype=np.int16).reshape(-1),
    )


def _odometry(typestore, stamp_ns: int, position, quaternion, child_frame: str, seq: int | None):
    t = typestore.types
    point = t["geometry_msgs/msg/Point"](x=float(position[0]), y=float(position[1]), z=float(position[2]))
    q = t["geometry_msgs/msg/Quaternion"](
        x=float(quaternion[0]), y=float(quaternion[1]), z=float(quaternion[2]), w=float(quaternion[3])
    )
    pose = t["geometry_msgs/msg/PoseWithCovariance"](
        pose=t["geometry_msgs/msg/Pose"](position=point, orientation=q), covariance=np.zeros(36)
    )
    vec = t["geometry_msgs/msg/Vector3"]
    twist = t["geometry_msgs/msg/TwistWithCovariance"](
        twist=t["geometry_msgs/msg/Twist"](linear=vec(x=0.0, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=0.0)),
        covariance=np.zeros(36),
    )
    return t[rosmsgs.ODOMETRY_MSG](
        header=_header(typestore, stamp_ns, WORLD_FRAME, seq), child_frame_id=child_frame, pose=pose, twist=twist
    )


def _transform_stamped(typestore, stamp_ns: int, parent: str, child: str, transform: RigidTransform, seq: int | None):
    t = typestore.types
    tr, q = transform.translation, transform.quaternion
    return t["geometry_msgs/msg/TransformStamped"](
        header=_header(typestore, stamp_ns, parent, seq),
        child_frame_id=child,
        transform=t["geometry_msgs/msg/Transform"](
            translation=t["geometry_msgs/msg/Vector3"](x=float(tr[0]), y=float(tr[1]), z=float(tr[2])),
            rotation=t["geometry_msgs/msg/Quaternion"](x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
        ),
    )


# Writers -------------------------------------------------------------------------------------


class BagWriter:
    """ColoRadar topics into a ROS 1 bag (``ros_version=1``) or a ROS 2 bag (mcap or sqlite3)."""

    def __init__(self, path: str | Path, ros_version: int = 1, storage: str = "mcap", rig: SensorRig | None = None):
        self.path = Path(path)
        self.ros_version = ros_version
        self.rig = rig or SensorRig.coloradar()
        if self.path.exists():
            raise RecordingError(f"{self.path}: exists already, not overwriting")
        if ros_version == 1:
            from rosbags.rosbag1 import Writer

            self.typestore = rosmsgs.ros1_typestore()
            self.writer = Writer(self.path)
            self._serialize = self.typestore.serialize_ros1
        elif ros_version == 2:
            from rosbags.rosbag2 import StoragePlugin, Writer

            plugins = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
            if storage not in plugins:
                raise RecordingError(f"ROS 2 storage must be one of {sorted(plugins)}, got {storage!r}")
            self.typestore = rosmsgs.ros2_typestore()
            self.writer = Writer(self.path, version=9, storage_plugin=plugins[storage])
            self._serialize = self.typestore.serialize_cdr
        else:
            raise RecordingError(f"ros_version must be 1 or 2, got {ros_version!r}")
        self.writer.open()
        self._connections = {}
        self._seq: dict[str, int] = {}

    def _connection(self, topic: str, msgtype: str):
        if topic not in self._connections:
            self._connections[topic] = self.writer.add_connection(topic, msgtype, typestore=self.typestore)
        return self._connections[topic]

    def _next_seq(self, topic: str) -> int | None:
        if self.ros_version != 1:
            return None
        self._seq[topic] = self._seq.get(topic, -1) + 1
        return self._seq[topic]

    def _write(self, topic: str, msgtype: str, stamp_ns: int, msg) -> None:
        self.writer.write(self._connection(topic, msgtype), int(stamp_ns), self._serialize(msg, msgtype))

    def write_radar(self, stamp_ns: int, samples: np.ndarray, waveform: Waveform) -> None:
        msg = _radar_cube(
            self.typestore, stamp_ns, self.rig.radar_frame, samples, waveform, self._next_seq(RADAR_CUBE_TOPIC)
        )
        self._write(RADAR_CUBE_TOPIC, rosmsgs.RADAR_CUBE_MSG, stamp_ns, msg)

    def write_lidar(self, stamp_ns: int, points: np.ndarray) -> None:
        msg = _pointcloud2(self.typestore, stamp_ns, self.rig.lidar_frame, points, self._next_seq(LIDAR_TOPIC))
        self._write(LIDAR_TOPIC, rosmsgs.POINT_CLOUD2_MSG, stamp_ns, msg)

    def write_pose(self, stamp_ns: int, position, quaternion) -> None:
        """Ground truth (base in world) on /lidar_ground_truth, and world -> base plus the rig on /tf."""
        msg = _odometry(
            self.typestore, stamp_ns, position, quaternion, self.rig.base_frame, self._next_seq(GROUND_TRUTH_TOPIC)
        )
        self._write(GROUND_TRUTH_TOPIC, rosmsgs.ODOMETRY_MSG, stamp_ns, msg)
        base = RigidTransform.from_quaternion(position, quaternion)
        transforms = [
            _transform_stamped(self.typestore, stamp_ns, WORLD_FRAME, self.rig.base_frame, base, None),
            _transform_stamped(
                self.typestore, stamp_ns, self.rig.base_frame, self.rig.radar_frame, self.rig.base_to_radar, None
            ),
            _transform_stamped(
                self.typestore, stamp_ns, self.rig.base_frame, self.rig.lidar_frame, self.rig.base_to_lidar, None
            ),
        ]
        tf = self.typestore.types[rosmsgs.TF_MESSAGE_MSG](transforms=transforms)
        self._write(TF_TOPIC, rosmsgs.TF_MESSAGE_MSG, stamp_ns, tf)

    def close(self) -> None:
        self.writer.close()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class ExportWriter:
    """One run in ColoRadar's export layout."""

    def __init__(self, run_dir: str | Path):
        self.run_dir = Path(run_dir)
        self.radar_dir = self.run_dir / "single_chip" / "adc_samples" / "data"
        self.lidar_dir = self.run_dir / "lidar" / "pointclouds"
        self.gt_dir = self.run_dir / "groundtruth"
        for d in (self.radar_dir, self.lidar_dir, self.gt_dir):
            d.mkdir(parents=True, exist_ok=True)
        self.radar_stamps: list[int] = []
        self.lidar_stamps: list[int] = []
        self.pose_stamps: list[int] = []
        self.poses: list[str] = []

    def write_radar(self, stamp_ns: int, samples: np.ndarray, waveform: Waveform | None = None) -> None:
        np.ascontiguousarray(samples, dtype="<i2").tofile(self.radar_dir / f"frame_{len(self.radar_stamps)}.bin")
        self.radar_stamps.append(int(stamp_ns))

    def write_lidar(self, stamp_ns: int, points: np.ndarray) -> None:
        np.ascontiguousarray(points, dtype="<f4").reshape(-1, 4).tofile(
            self.lidar_dir / f"lidar_pointcloud_{len(self.lidar_stamps)}.bin"
        )
        self.lidar_stamps.append(int(stamp_ns))

    def write_pose(self, stamp_ns: int, position, quaternion) -> None:
        self.pose_stamps.append(int(stamp_ns))
        self.poses.append(" ".join(repr(float(v)) for v in (*position, *quaternion)))

    def close(self) -> None:
        for path, stamps in (
            (self.run_dir / "single_chip" / "adc_samples" / "timestamps.txt", self.radar_stamps),
            (self.run_dir / "lidar" / "timestamps.txt", self.lidar_stamps),
            (self.gt_dir / "timestamps.txt", self.pose_stamps),
        ):
            path.write_text("".join(format_stamp(s) + "\n" for s in stamps))
        (self.gt_dir / "groundtruth_poses.txt").write_text("".join(p + "\n" for p in self.poses))

    def __enter__(self) -> ExportWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# Readers -------------------------------------------------------------------------------------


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

    def _raw(self):
        """(topic, msgtype, raw bytes, deserialize) of every message, in recording order."""
        from rosbags.highlevel import AnyReader
        from rosbags.rosbag1 import ReaderError as Ros1ReaderError
        from rosbags.rosbag2 import ReaderError as Ros2ReaderError

        if self.path.is_file() and self.path.suffix in (".mcap", ".db3"):
            yield from salvage(self.path, self)  # a bare storage file: read it sequentially
            return
        paths = [self.path]
        store = rosmsgs.ros1_typestore() if self.path.is_file() else rosmsgs.ros2_typestore()
        try:
            reader = AnyReader(paths, default_typestore=store)
            reader.open()
        except (Ros1ReaderError, Ros2ReaderError, Exception) as exc:  # noqa: BLE001 - any failure: try salvaging
            reason = str(exc) or type(exc).__name__
            self.warn(f"{self.path}: cannot be read normally ({reason}); reading it record by record up to the damage")
            yield from salvage(self.path, self)
            return
        try:
            topics = {c.topic for c in reader.connections}
            self._check_topics(topics)
            wanted = [c for c in reader.connections if c.topic in (RADAR_CUBE_TOPIC, LIDAR_TOPIC, GROUND_TRUTH_TOPIC)]
            iterator = reader.messages(connections=wanted)
            while True:
                try:
                    connection, _, raw = next(iterator)
                except StopIteration:
                    break
                except Exception as exc:  # noqa: BLE001 - damage inside an indexed bag
                    self.warn(f"{self.path}: reading stopped at damaged data ({exc}); keeping the messages before it")
                    break
                yield connection.topic, connection.msgtype, raw, reader.deserialize
        finally:
            reader.close()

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
        for topic, msgtype, raw, deserialize in self._raw():
            try:
                msg = deserialize(raw, msgtype)
            except Exception as exc:  # noqa: BLE001 - one bad message must not end the run
                self.warn(f"{self.path}: a {topic} message cannot be decoded ({exc}); skipped")
                continue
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
                    _stamp_ns(msg.header.stamp),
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
                    points = cloud_to_points(msg, f"{self.path} {topic} message {index}")
                except RecordingError as exc:
                    self.warn(f"{exc}; skipped")
                    continue
                yield LidarMessage(_stamp_ns(msg.header.stamp), points, msg.header.frame_id, index)
            elif topic == GROUND_TRUTH_TOPIC:
                p, q = msg.pose.pose.position, msg.pose.pose.orientation
                yield PoseMessage(
                    _stamp_ns(msg.header.stamp), np.array([p.x, p.y, p.z]), np.array([q.x, q.y, q.z, q.w])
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


# Salvaging damaged bags ----------------------------------------------------------------------


def salvage(path: Path, recording: Recording):
    """Messages of a bag read record by record (no index needed); stops with a warning at damage."""
    if path.is_dir():
        files = sorted(path.glob("*.mcap")) + sorted(path.glob("*.db3"))
        if not files:
            raise RecordingError(f"{path}: ROS 2 bag folder without .mcap or .db3 files")
    else:
        files = [path]
    for file in files:
        with open(file, "rb") as handle:
            magic = handle.read(13)
        if magic.startswith(b"#ROSBAG V2.0"):
            yield from _salvage_ros1(file, recording)
        elif magic.startswith(b"\x89MCAP0\r\n"):
            yield from _salvage_mcap(file, recording)
        elif magic.startswith(b"SQLite format"):
            yield from _salvage_sqlite(file, recording)
        else:
            raise RecordingError(f"{file}: not a ROS 1 bag, MCAP or sqlite3 file")


def _typestore_for(defs: dict, base, parse_idl: bool = False):
    """A typestore with the recording's own definitions registered where the base lacks them."""
    from rosbags.typesys import get_types_from_idl, get_types_from_msg

    store = base
    for msgtype, (encoding, text) in defs.items():
        if msgtype in store.types or not text:
            continue
        try:
            types = get_types_from_idl(text) if encoding == "ros2idl" else get_types_from_msg(text, msgtype)
            store.register(types)
        except Exception as exc:  # noqa: BLE001
            log.warning("cannot register %s from the recording (%s)", msgtype, exc)
    return store


_WANTED = (RADAR_CUBE_TOPIC, LIDAR_TOPIC, GROUND_TRUTH_TOPIC, TF_TOPIC)


def _salvage_ros1(path: Path, recording: Recording):
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    ours = rosmsgs.ros1_typestore()
    connections: dict[int, tuple] = {}

    def header_fields(buf: bytes) -> dict[str, bytes]:
        fields, pos = {}, 0
        while pos + 4 <= len(buf):
            (n,) = struct.unpack_from("<I", buf, pos)
            item = buf[pos + 4 : pos + 4 + n]
            pos += 4 + n
            key, _, value = item.partition(b"=")
            fields[key.decode(errors="replace")] = value
        return fields

    def records(stream):
        while True:
            head = stream.read(4)
            if len(head) < 4:
                return
            (hlen,) = struct.unpack("<I", head)
            hbuf = stream.read(hlen)
            dlen_raw = stream.read(4)
            if len(hbuf) < hlen or len(dlen_raw) < 4:
                raise EOFError("record header cut short")
            (dlen,) = struct.unpack("<I", dlen_raw)
            data = stream.read(dlen)
            if len(data) < dlen:
                raise EOFError("record data cut short")
            yield header_fields(hbuf), data

    def handle(fields, data):
        op = fields.get("op", b"\x00")[0]
        if op == 0x07:
            (conn,) = struct.unpack("<I", fields["conn"])
            info = header_fields(data)
            msgtype = info.get("type", b"").decode()
            name = msgtype if "/msg/" in msgtype else msgtype.replace("/", "/msg/", 1)
            md5 = info.get("md5sum", b"").decode()
            definition = info.get("message_definition", b"").decode(errors="replace")
            if name in ours.types and ours.generate_msgdef(name)[1] == md5:
                deserialize = ours.deserialize_ros1
            else:
                if name not in store.types and definition:
                    _typestore_for({name: ("ros1msg", definition)}, store)
                deserialize = store.deserialize_ros1
            connections[conn] = (fields["topic"].decode(), name, deserialize)
        elif op == 0x02:
            (conn,) = struct.unpack("<I", fields["conn"])
            if conn in connections:
                topic, name, deserialize = connections[conn]
                if topic in _WANTED:
                    return topic, name, data, deserialize
        return None

    with open(path, "rb") as bio:
        bio.readline()
        try:
            for fields, data in records(bio):
                op = fields.get("op", b"\x00")[0]
                if op == 0x05:
                    compression = fields.get("compression", b"none").decode()
                    if compression == "bz2":
                        data = bz2.decompress(data)
                    elif compression == "lz4":
                        from lz4.frame import decompress

                        data = decompress(data)
                    for inner_fields, inner in records(BytesIO(data)):
                        out = handle(inner_fields, inner)
                        if out:
                            yield out
                else:
                    out = handle(fields, data)
                    if out:
                        yield out
        except (EOFError, KeyError, struct.error, OSError, ValueError) as exc:
            recording.warn(f"{path}: truncated or damaged after the last complete chunk ({exc}); later messages lost")


def _salvage_mcap(path: Path, recording: Recording):
    from rosbags.typesys import Stores, get_typestore

    ours = rosmsgs.ros2_typestore()
    store = get_typestore(Stores.ROS2_JAZZY)
    schemas: dict[int, tuple[str, str, str]] = {}
    channels: dict[int, tuple[str, str]] = {}

    def u16(b, o):
        return struct.unpack_from("<H", b, o)[0]

    def string(b, o):
        (n,) = struct.unpack_from("<I", b, o)
        return b[o + 4 : o + 4 + n].decode(errors="replace"), o + 4 + n

    def parse(stream, size=None):
        while size is None or stream.tell() < size:
            op_raw = stream.read(1)
            if not op_raw:
                return
            length_raw = stream.read(8)
            if len(length_raw) < 8:
                raise EOFError("record length cut short")
            (length,) = struct.unpack("<Q", length_raw)
            body = stream.read(length)
            if len(body) < length:
                raise EOFError("record cut short")
            yield op_raw[0], body

    def handle(op, body):
        if op == 0x03:
            sid = u16(body, 0)
            name, o = string(body, 2)
            encoding, o = string(body, o)
            (n,) = struct.unpack_from("<I", body, o)
            schemas[sid] = (name, encoding, body[o + 4 : o + 4 + n].decode(errors="replace"))
        elif op == 0x04:
            cid, sid = u16(body, 0), u16(body, 2)
            topic, _ = string(body, 4)
            name, encoding, text = schemas.get(sid, ("", "", ""))
            channels[cid] = (topic, name)
            if name and name not in ours.types and name not in store.types:
                _typestore_for({name: (encoding, text)}, store)
        elif op == 0x05:
            cid = u16(body, 0)
            if cid in channels and channels[cid][0] in _WANTED:
                topic, name = channels[cid]
                data = body[22:]
                deserialize = ours.deserialize_cdr if name in ours.types else store.deserialize_cdr
                return topic, name, data, deserialize
        return None

    with open(path, "rb") as bio:
        bio.read(8)
        try:
            for op, body in parse(bio):
                if op == 0x06:
                    _, _, uncompressed, _crc = struct.unpack_from("<QQQI", body, 0)
                    compression, o = string(body, 28)
                    (n,) = struct.unpack_from("<Q", body, o)
                    data = body[o + 8 : o + 8 + n]
                    if compression == "zstd":
                        from backports import zstd

                        data = zstd.decompress(data)
                    elif compression == "lz4":
                        from lz4.frame import decompress

                        data = decompress(data)
                    for inner_op, inner in parse(BytesIO(data), len(data)):
                        out = handle(inner_op, inner)
                        if out:
                            yield out
                elif op == 0x02:
                    return
                else:
                    out = handle(op, body)
                    if out:
                        yield out
        except (EOFError, struct.error, OSError, ValueError) as exc:
            recording.warn(f"{path}: truncated or damaged after the last complete chunk ({exc}); later messages lost")


def _salvage_sqlite(path: Path, recording: Recording):
    """Rows of a (possibly truncated) rosbag2 sqlite3 file, in timestamp order as far as readable.

    A truncated database is shorter than its header's page count, which sqlite reports as
    malformed; a copy padded with empty pages to that size opens, and its intact pages are read.
    """
    import tempfile

    ours = rosmsgs.ros2_typestore()
    with open(path, "rb") as handle:
        header = handle.read(100)
    size = path.stat().st_size
    temp = None
    source = path
    if len(header) == 100:
        page_size = struct.unpack(">H", header[16:18])[0] or 65536
        (pages,) = struct.unpack(">I", header[28:32])
        if pages and size < page_size * pages:
            temp = tempfile.NamedTemporaryFile(suffix=".db3", delete=False)
            with open(path, "rb") as handle:
                shutil.copyfileobj(handle, temp)
            temp.truncate(page_size * pages)
            temp.close()
            source = Path(temp.name)
    try:
        try:
            db = sqlite3.connect(f"file:{source}?mode=ro", uri=True)
            topics = {row[0]: (row[1], row[2]) for row in db.execute("SELECT id, name, type FROM topics")}
        except sqlite3.DatabaseError as exc:
            raise RecordingError(f"{path}: unreadable sqlite3 bag ({exc})") from None
        try:
            cursor = db.execute("SELECT topic_id, data FROM messages ORDER BY id")
            while True:
                try:
                    row = cursor.fetchone()
                except sqlite3.DatabaseError as exc:
                    recording.warn(f"{path}: truncated or damaged ({exc}); later messages lost")
                    return
                if row is None:
                    if temp is not None:
                        recording.warn(f"{path}: truncated; later messages lost")
                    return
                topic, name = topics.get(row[0], ("", ""))
                if topic in _WANTED and name in ours.types:
                    yield topic, name, bytes(row[1]), ours.deserialize_cdr
        finally:
            db.close()
    finally:
        if temp is not None:
            Path(temp.name).unlink(missing_ok=True)


# Runs and splits -----------------------------------------------------------------------------

RUN_NAME = re.compile(r"^(?:(?P<date>\d{1,2}_\d{1,2}_\d{4})_)?(?P<scene>[A-Za-z][A-Za-z0-9_]*?)_run(?P<run>\d+)$")
PAPER_TRAIN_RUNS = 3
PAPER_EXCLUDED = {("longboard", 5)}


@dataclass(frozen=True)
class RunInfo:
    name: str
    scene: str
    run: int
    path: Path


def parse_run_name(name: str) -> tuple[str, int] | None:
    stem = name
    for suffix in (".bag", ".mcap", ".db3"):
        if stem.endswith(suffix):
            stem = stem[: -len(suffix)]
    match = RUN_NAME.match(stem)
    if not match:
        return None
    return match.group("scene"), int(match.group("run"))


def find_runs(root: str | Path) -> list[RunInfo]:
    """Runs under a ColoRadar (or simulator) root: export folders, ``.bag`` files, ROS 2 bag folders."""
    root = Path(root)
    if not root.is_dir():
        raise RecordingError(f"{root}: not a folder")
    try:
        entries = sorted(root.iterdir())
    except OSError as exc:
        raise RecordingError(f"{root}: cannot list the folder ({exc.strerror})") from None
    runs = []
    for entry in entries:
        parsed = parse_run_name(entry.name)
        if parsed is None:
            continue
        if entry.is_dir() or entry.suffix in (".bag", ".mcap", ".db3"):
            name = entry.name if entry.is_dir() else entry.stem
            runs.append(RunInfo(name, parsed[0], parsed[1], entry))
    return runs


def paper_split(runs: list[RunInfo]) -> dict[str, str]:
    """The paper's split: the first three runs of each scene train, the rest test; longboard run 5 excluded."""
    split = {}
    by_scene: dict[str, list[RunInfo]] = {}
    for run in runs:
        by_scene.setdefault(run.scene, []).append(run)
    for scene, scene_runs in by_scene.items():
        ordered = sorted(scene_runs, key=lambda r: r.run)
        for i, run in enumerate(ordered):
            if (scene, run.run) in PAPER_EXCLUDED:
                split[run.name] = "excluded"
            else:
                split[run.name] = "train" if i < PAPER_TRAIN_RUNS else "test"
    return split


# Pairing -------------------------------------------------------------------------------------


@dataclass
class PairedFrame:
    radar: RadarMessage
    lidar: LidarMessage

    @property
    def offset_ns(self) -> int:
        return self.lidar.stamp_ns - self.radar.stamp_ns


def pair_frames(messages, max_offset_s: float = 0.05, poses: list | None = None, stats: dict | None = None):
    """Pair every radar frame with the LiDAR scan nearest in time (at most ``max_offset_s`` away).

    Streams: a radar frame is resolved once a scan later than it by more than the maximum
    offset has arrived (or at the end). Pose messages are appended to ``poses``. ``stats``
    receives the counts of paired and unpaired frames.
    """
    max_offset = int(round(max_offset_s * 1e9))
    lidar: list[LidarMessage] = []
    pending: list[RadarMessage] = []
    stats = stats if stats is not None else {}
    stats.setdefault("paired", 0)
    stats.setdefault("unpaired", 0)

    def resolve(radar: RadarMessage):
        if not lidar:
            stats["unpaired"] += 1
            return None
        stamps = np.array([s.stamp_ns for s in lidar])
        best = int(np.argmin(np.abs(stamps - radar.stamp_ns)))
        if abs(int(stamps[best]) - radar.stamp_ns) > max_offset:
            stats["unpaired"] += 1
            return None
        stats["paired"] += 1
        return PairedFrame(radar, lidar[best])

    for msg in messages:
        if isinstance(msg, RadarMessage):
            pending.append(msg)
        elif isinstance(msg, LidarMessage):
            lidar.append(msg)
            latest = msg.stamp_ns
            while pending and pending[0].stamp_ns + max_offset < latest:
                pair = resolve(pending.pop(0))
                if pair:
                    yield pair
            horizon = (pending[0].stamp_ns if pending else latest) - 2 * max_offset
            while len(lidar) > 2 and lidar[1].stamp_ns < horizon:
                lidar.pop(0)
        elif isinstance(msg, PoseMessage) and poses is not None:
            poses.append(msg)
    for radar in pending:
        pair = resolve(radar)
        if pair:
            yield pair
