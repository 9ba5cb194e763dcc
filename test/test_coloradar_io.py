"""ColoRadar formats: writers and readers round trip, ROS 1 md5, damaged input, pairing, runs and splits."""

import hashlib
import re
from pathlib import Path

import numpy as np
import pytest

from radar_diffusion_ros import resources
from radar_diffusion_ros.data import rosmsgs
from radar_diffusion_ros.data.coloradar import (
    BagWriter,
    Calibration,
    ExportWriter,
    LidarMessage,
    PoseMessage,
    RadarMessage,
    RecordingError,
    RunInfo,
    find_runs,
    format_stamp,
    open_recording,
    pair_frames,
    paper_split,
    parse_stamp,
    write_calibration,
)
from radar_diffusion_ros.geometry import RigidTransform, SensorRig, TransformError, load_coloradar_transform
from radar_diffusion_ros.pointcloud2 import read_points
from radar_diffusion_ros.sim.scenes import make_scene
from radar_diffusion_ros.sim.sequence import SequenceParams, SequenceSimulator

REPO = Path(__file__).resolve().parents[1]

# DESIGN.md section 4, verbatim.
RADAR_CUBE_DEFINITION = """std_msgs/Header header
uint8 num_rx
uint8 num_tx
int8[] tx_order
uint32 num_adc_samples_per_chirp
uint32 num_chirps_per_frame
uint32 adc_sample_frequency # in Hz
float32 start_frequency # in Hz
float32 idle_time # in seconds
float32 adc_start_time # in seconds
float32 ramp_end_time # in seconds
float32 frequency_slope # in Hz/s
int16[] samples
"""
HEADER_DEFINITION = "uint32 seq\ntime stamp\nstring frame_id\n"
BUILTIN = {
    "bool",
    "int8",
    "uint8",
    "int16",
    "uint16",
    "int32",
    "uint32",
    "int64",
    "uint64",
    "float32",
    "float64",
    "string",
    "time",
    "duration",
    "byte",
    "char",
}


def ros1_md5(text: str, dependencies: dict[str, str]) -> str:
    """genmsg's algorithm: comments stripped, constants first, nested types replaced by their md5."""
    constants, fields = [], []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        kind, rest = line.split(None, 1)
        if "=" in rest:
            name, value = rest.split("=", 1)
            constants.append(f"{kind} {name.strip()}={value.strip()}")
            continue
        base = re.sub(r"\[.*\]$", "", kind)
        if base in BUILTIN:
            fields.append(f"{kind} {rest.strip()}")
        else:
            fields.append(f"{dependencies[base]} {rest.strip()}")
    return hashlib.md5("\n".join(constants + fields).encode()).hexdigest()


HEADER_MD5 = ros1_md5(HEADER_DEFINITION, {})
RADAR_CUBE_MD5 = ros1_md5(RADAR_CUBE_DEFINITION, {"std_msgs/Header": HEADER_MD5})


def test_independent_md5_matches_ros1_for_the_header():
    assert HEADER_MD5 == "2176decaecbce78abc3b96ef049fabed"


def test_packaged_message_definitions_are_the_interface_package():
    for name in ("RadarCubeMsg", "MimoMsg"):
        packaged = (resources.MESSAGE_DEFINITIONS_DIR / "dca1000_device" / "msg" / f"{name}.msg").read_text()
        assert packaged == (REPO / "interfaces" / "dca1000_device" / "msg" / f"{name}.msg").read_text()
    assert (
        resources.MESSAGE_DEFINITIONS_DIR / "dca1000_device" / "msg" / "RadarCubeMsg.msg"
    ).read_text() == RADAR_CUBE_DEFINITION


@pytest.fixture(scope="module")
def recorded():
    """A short simulated sequence: radar frames, LiDAR scans and ground-truth poses."""
    sim = SequenceSimulator(make_scene("lab", 2), 4, params=SequenceParams(num_frames=5))
    radar = [sim.radar_frame(i) for i in range(5)]
    lidar = [sim.lidar_scan(i) for i in range(len(sim.lidar_times_s))]
    return sim, radar, lidar, sim.ground_truth()


def write_recording(writer, recorded, radar_count=None):
    sim, radar, lidar, (stamps, positions, quaternions) = recorded
    events = [(r.stamp_ns, 0, i) for i, r in enumerate(radar[:radar_count])]
    events += [(s.stamp_ns, 1, i) for i, s in enumerate(lidar)]
    events += [(int(s), 2, i) for i, s in enumerate(stamps)]
    for stamp, kind, i in sorted(events):
        if kind == 0:
            writer.write_radar(stamp, radar[i].samples, sim.radar.config.waveform)
        elif kind == 1:
            writer.write_lidar(stamp, lidar[i].points)
        else:
            writer.write_pose(stamp, positions[i], quaternions[i])
    writer.close()


def split_messages(recording):
    messages = list(recording.messages())
    return (
        [m for m in messages if isinstance(m, RadarMessage)],
        [m for m in messages if isinstance(m, LidarMessage)],
        [m for m in messages if isinstance(m, PoseMessage)],
    )


def assert_identical(recorded, radar, lidar, poses):
    sim, radar_in, lidar_in, (stamps, positions, quaternions) = recorded
    assert [m.stamp_ns for m in radar] == [f.stamp_ns for f in radar_in]
    assert all(np.array_equal(a.samples, b.samples) and a.samples.dtype == np.int16 for a, b in zip(radar, radar_in))
    assert [m.stamp_ns for m in lidar] == [s.stamp_ns for s in lidar_in]
    assert all(np.array_equal(a.points, b.points) and a.points.dtype == np.float32 for a, b in zip(lidar, lidar_in))
    assert [p.stamp_ns for p in poses] == [int(s) for s in stamps]
    assert np.array_equal(np.array([p.position for p in poses]), positions)
    assert np.array_equal(np.array([p.quaternion for p in poses]), quaternions)
    assert all(m.waveform.same_frame_layout(sim.radar.config.waveform) for m in radar)


@pytest.mark.parametrize("fmt", ["rosbag1", "mcap", "sqlite3", "export"])
def test_round_trip_is_exact(tmp_path, recorded, fmt):
    path = tmp_path / "12_21_2020_lab_run0"
    if fmt == "rosbag1":
        path = path.with_suffix(".bag")
        writer = BagWriter(path, 1)
    elif fmt == "export":
        writer = ExportWriter(path)
    else:
        writer = BagWriter(path, 2, fmt)
    write_recording(writer, recorded)
    recording = open_recording(path)
    assert_identical(recorded, *split_messages(recording))
    assert recording.warnings == []


def test_ros1_bag_is_read_by_anyreader_with_the_ros1_md5(tmp_path, recorded):
    from rosbags.highlevel import AnyReader

    path = tmp_path / "run.bag"
    write_recording(BagWriter(path, 1), recorded)
    with AnyReader([path]) as reader:
        connections = {c.topic: c for c in reader.connections}
        assert set(connections) == {"/dca_node/data_cube", "/os1_cloud_node/points", "/lidar_ground_truth", "/tf"}
        cube = connections["/dca_node/data_cube"]
        assert cube.msgtype == "dca1000_device/msg/RadarCubeMsg"
        assert cube.digest == RADAR_CUBE_MD5
        assert (
            connections["/os1_cloud_node/points"].digest == "1158d486dd51d683ce2f1be655c3c181"
        )  # sensor_msgs/PointCloud2
        assert connections["/lidar_ground_truth"].digest == "cd5e73d190d741a2f92e81eda573aca7"  # nav_msgs/Odometry
        assert connections["/tf"].digest == "94810edda583a504dfda3829e70d7eec"  # tf2_msgs/TFMessage
        for connection, _, raw in reader.messages(connections=[cube]):
            msg = reader.deserialize(raw, connection.msgtype)
            assert (msg.num_tx, msg.num_rx, msg.num_chirps_per_frame, msg.num_adc_samples_per_chirp) == (3, 4, 128, 128)
            assert len(msg.samples) == 393_216 and msg.header.frame_id == "single_chip"
            break
        tf = next(c for c in reader.connections if c.topic == "/tf")
        for connection, _, raw in reader.messages(connections=[tf]):
            msg = reader.deserialize(raw, connection.msgtype)
            frames = {(t.header.frame_id, t.child_frame_id) for t in msg.transforms}
            assert frames == {
                ("world", "imu_viz_link"),
                ("imu_viz_link", "single_chip"),
                ("imu_viz_link", "os1_sensor"),
            }
            break


def test_ros2_bag_registers_the_message_type_hash(tmp_path, recorded):
    path = tmp_path / "ros2"
    write_recording(BagWriter(path, 2, "mcap"), recorded, radar_count=1)
    text = (path / "metadata.yaml").read_text()
    assert "dca1000_device/msg/RadarCubeMsg" in text
    assert rosmsgs.ros2_typestore().hash_rihs01("dca1000_device/msg/RadarCubeMsg") in text


@pytest.mark.parametrize("fmt", ["rosbag1", "mcap", "sqlite3"])
def test_truncated_bag_keeps_the_frames_before_the_damage(tmp_path, recorded, fmt):
    path = tmp_path / "run"
    if fmt == "rosbag1":
        path = path.with_suffix(".bag")
        writer = BagWriter(path, 1)
    else:
        writer = BagWriter(path, 2, fmt)
    write_recording(writer, recorded)
    storage = path if path.is_file() else next(p for p in path.iterdir() if p.suffix in (".mcap", ".db3"))
    size = storage.stat().st_size
    with open(storage, "r+b") as handle:
        handle.truncate(int(size * 0.6))
    recording = open_recording(path)
    radar, lidar, _ = split_messages(recording)
    sim, radar_in, _, _ = recorded
    assert 1 <= len(radar) < len(radar_in)
    assert all(np.array_equal(a.samples, b.samples) for a, b in zip(radar, radar_in))
    assert len(lidar) >= 1
    assert any("truncated" in w or "damaged" in w for w in recording.warnings)
    assert any(str(storage.name) in w or str(path) in w for w in recording.warnings)


def test_missing_topic_is_named(tmp_path, recorded):
    path = tmp_path / "nolidar.bag"
    sim, radar, _, _ = recorded
    writer = BagWriter(path, 1)
    writer.write_radar(radar[0].stamp_ns, radar[0].samples, sim.radar.config.waveform)
    writer.close()
    with pytest.raises(RecordingError, match="/os1_cloud_node/points"):
        list(open_recording(path).messages())


def test_mismatched_frame_sizes_are_skipped_with_a_warning(tmp_path, recorded):
    path = tmp_path / "run_export"
    write_recording(ExportWriter(path), recorded)
    frame = path / "single_chip" / "adc_samples" / "data" / "frame_2.bin"
    frame.write_bytes(frame.read_bytes()[:1000])
    recording = open_recording(path)
    radar, _, _ = split_messages(recording)
    assert [m.index for m in radar] == [0, 1, 3, 4]
    assert any("frame 2" in w and "skipped" in w for w in recording.warnings)


def test_bad_export_and_calibration_files_are_named(tmp_path, recorded):
    path = tmp_path / "run_export"
    write_recording(ExportWriter(path), recorded)
    (path / "lidar" / "timestamps.txt").unlink()
    with pytest.raises(RecordingError, match=r"lidar/timestamps.txt"):
        open_recording(path)
    with pytest.raises(RecordingError, match="neither a ColoRadar export run"):
        open_recording(tmp_path)
    calib = write_calibration(tmp_path / "root")
    (calib / "transforms" / "base_to_lidar.txt").unlink()
    with pytest.raises(RecordingError, match="base_to_lidar.txt"):
        Calibration.from_dir(calib)
    (calib / "single_chip" / "waveform_cfg.txt").write_text("num_rx 4\n")
    with pytest.raises(RecordingError, match="waveform_cfg.txt"):
        Calibration.from_dir(calib)


def test_written_calibration_reads_back_as_the_packaged_one(tmp_path):
    calib = Calibration.from_dir(write_calibration(tmp_path))
    packaged = Calibration.packaged()
    np.testing.assert_allclose(calib.rig.lidar_to_radar.as_matrix(), packaged.rig.lidar_to_radar.as_matrix(), atol=1e-9)
    assert calib.radar.waveform.same_frame_layout(packaged.radar.waveform)
    assert np.array_equal(calib.radar.coupling.signature, packaged.radar.coupling.signature)


def test_transforms_and_the_coloradar_rig():
    rig = SensorRig.coloradar()
    base_to_radar = load_coloradar_transform(resources.COLORADAR_TRANSFORMS_DIR / "base_to_single_chip.txt")
    assert np.allclose(base_to_radar.translation, [-0.145, 0.09, -0.025])
    expected = np.linalg.inv(rig.base_to_radar.as_matrix()) @ rig.base_to_lidar.as_matrix()
    assert np.allclose(rig.lidar_to_radar.as_matrix(), expected)
    # The OS1 looks backwards relative to the radar (ColoRadar's mounting): about 178 deg of yaw.
    assert abs(np.degrees(rig.lidar_to_radar.yaw_rad)) == pytest.approx(177.7, abs=0.2)
    point = np.array([[1.0, 2.0, 3.0]])
    assert np.allclose(rig.lidar_to_radar.inverse().apply(rig.lidar_to_radar.apply(point)), point)
    q = np.array([0.1, -0.3, 0.5, 0.8]) / np.linalg.norm([0.1, -0.3, 0.5, 0.8])
    assert np.allclose(RigidTransform.from_quaternion([0, 0, 0], q).quaternion, q)


def test_bad_transform_files_are_named(tmp_path):
    path = tmp_path / "base_to_lidar.txt"
    path.write_text("0 0 0\n0 0 0 0\n")
    with pytest.raises(TransformError, match="base_to_lidar.txt"):
        load_coloradar_transform(path)
    path.write_text("0 0\n")
    with pytest.raises(TransformError, match="base_to_lidar.txt"):
        load_coloradar_transform(path)
    with pytest.raises(TransformError, match="not found"):
        load_coloradar_transform(tmp_path / "missing.txt")


def test_pointcloud2_of_another_layout_is_read():
    """An Ouster-like cloud: extra fields, 48-byte points, two rows with padding, no-return points."""
    from rosbags.typesys import Stores, get_typestore

    types = get_typestore(Stores.ROS2_JAZZY).types
    dtype = np.dtype(
        {
            "names": ["x", "y", "z", "intensity", "t", "ring"],
            "formats": ["<f4", "<f4", "<f4", "<f4", "<u4", "<u2"],
            "offsets": [0, 4, 8, 16, 20, 24],
            "itemsize": 48,
        }
    )
    rows, width = 2, 5
    cloud = np.zeros(rows * width, dtype=dtype)
    rng = np.random.default_rng(0)
    xyz = rng.normal(size=(rows * width, 3)).astype(np.float32)
    cloud["x"], cloud["y"], cloud["z"] = xyz.T
    cloud["intensity"] = np.arange(rows * width)
    cloud["x"][3] = cloud["y"][3] = cloud["z"][3] = 0.0  # no return
    row_step = 48 * width + 16
    data = np.zeros(rows * row_step, dtype=np.uint8)
    raw = cloud.view(np.uint8).reshape(rows, width * 48)
    for r in range(rows):
        data[r * row_step : r * row_step + width * 48] = raw[r]
    Field = types["sensor_msgs/msg/PointField"]
    fields = [
        Field(name="x", offset=0, datatype=7, count=1),
        Field(name="y", offset=4, datatype=7, count=1),
        Field(name="z", offset=8, datatype=7, count=1),
        Field(name="intensity", offset=16, datatype=7, count=1),
        Field(name="t", offset=20, datatype=6, count=1),
        Field(name="ring", offset=24, datatype=4, count=1),
    ]
    header = types["std_msgs/msg/Header"](stamp=types["builtin_interfaces/msg/Time"](sec=1, nanosec=2), frame_id="os1")
    msg = types["sensor_msgs/msg/PointCloud2"](
        header=header,
        height=rows,
        width=width,
        fields=fields,
        is_bigendian=False,
        point_step=48,
        row_step=row_step,
        data=data,
        is_dense=False,
    )
    assert read_points(msg).shape == (10, 4)
    points = read_points(msg, drop_invalid=True)
    keep = np.ones(rows * width, dtype=bool)
    keep[3] = False
    assert points.shape == (9, 4)
    assert np.array_equal(points[:, :3], xyz[keep])
    assert np.array_equal(points[:, 3], np.arange(rows * width)[keep].astype(np.float32))


def test_stamps_as_text_are_exact():
    for stamp in (0, 1, 1_600_000_000_123_456_789, 1_608_584_406_443_386_000):
        assert parse_stamp(format_stamp(stamp)) == stamp
    assert parse_stamp("1608584406.443386") == 1_608_584_406_443_386_000
    with pytest.raises(RecordingError, match="timestamps.txt"):
        parse_stamp("abc", "timestamps.txt line 3")


def test_pairing_with_jittered_stamps_takes_the_nearest_scan_within_the_offset():
    rng = np.random.default_rng(7)
    radar_t = np.arange(40) * 0.1 + rng.normal(0, 0.01, 40)
    lidar_t = 0.037 + np.arange(40) * 0.1 + rng.normal(0, 0.01, 40)
    lidar_t = np.delete(lidar_t, [10, 11, 12])  # a gap: frames there pair with nothing close enough
    messages = [RadarMessage(int(t * 1e9), np.zeros(0, np.int16), None, index=i) for i, t in enumerate(radar_t)]
    messages += [LidarMessage(int(t * 1e9), np.zeros((0, 4), np.float32), index=i) for i, t in enumerate(lidar_t)]
    messages.sort(key=lambda m: m.stamp_ns)
    stats = {}
    pairs = list(pair_frames(messages, max_offset_s=0.06, stats=stats))
    lidar_ns = np.array([int(t * 1e9) for t in lidar_t])
    expected = []
    for i, t in enumerate(radar_t):
        best = int(np.argmin(np.abs(lidar_ns - int(t * 1e9))))
        if abs(lidar_ns[best] - int(t * 1e9)) <= 0.06e9:
            expected.append((i, best))
    assert [(p.radar.index, p.lidar.index) for p in pairs] == expected
    assert stats["paired"] == len(expected) and stats["unpaired"] == 40 - len(expected) > 0
    assert all(abs(p.lidar.stamp_ns - p.radar.stamp_ns) <= 0.06e9 for p in pairs)


def test_runs_are_found_and_split_as_in_the_paper(tmp_path):
    names = [f"12_21_2020_ec_hallways_run{i}" for i in range(5)] + [f"2_28_2021_longboard_run{i}" for i in range(8)]
    for name in names:
        (tmp_path / name).mkdir()
    (tmp_path / "3_1_2021_arpg_lab_run0.bag").write_bytes(b"")
    (tmp_path / "calib").mkdir()
    (tmp_path / "notes").mkdir()
    runs = find_runs(tmp_path)
    assert sorted(r.name for r in runs) == sorted(names + ["3_1_2021_arpg_lab_run0"])
    assert {r.scene for r in runs} == {"ec_hallways", "longboard", "arpg_lab"}
    split = paper_split(runs)
    assert [split[f"12_21_2020_ec_hallways_run{i}"] for i in range(5)] == ["train"] * 3 + ["test"] * 2
    assert [split[f"2_28_2021_longboard_run{i}"] for i in range(8)] == ["train"] * 3 + ["test"] * 2 + ["excluded"] + [
        "test"
    ] * 2
    assert split["3_1_2021_arpg_lab_run0"] == "train"
    assert paper_split([RunInfo("x_run9", "x", 9, tmp_path)]) == {"x_run9": "train"}
