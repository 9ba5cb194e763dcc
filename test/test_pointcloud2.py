"""The package's one PointCloud2 reader and writer: rosbags and rclpy messages, any layout."""

import numpy as np
import pytest

from radar_diffusion_ros.data import rosmsgs
from radar_diffusion_ros.pointcloud2 import PointCloud2Error, read_points, write_points


def _points(n=7, seed=0):
    return np.random.default_rng(seed).normal(size=(n, 4)).astype(np.float32)


@pytest.mark.parametrize("ros_version", [1, 2])
def test_written_cloud_serialises_and_reads_back_exactly(ros_version):
    store = rosmsgs.ros1_typestore() if ros_version == 1 else rosmsgs.ros2_typestore()
    types = store.types
    stamp = types["builtin_interfaces/msg/Time"](sec=3, nanosec=4)
    header_type = types["std_msgs/msg/Header"]
    fields = header_type.__dataclass_fields__
    header = (
        header_type(seq=0, stamp=stamp, frame_id="os1") if "seq" in fields else header_type(stamp=stamp, frame_id="os1")
    )
    points = _points()
    msg = write_points(store, points, header)
    assert (msg.height, msg.width, msg.point_step, msg.row_step, msg.is_bigendian) == (1, 7, 16, 112, False)
    if ros_version == 1:
        raw = store.serialize_ros1(msg, "sensor_msgs/msg/PointCloud2")
        back = store.deserialize_ros1(raw, "sensor_msgs/msg/PointCloud2")
    else:
        raw = store.serialize_cdr(msg, "sensor_msgs/msg/PointCloud2")
        back = store.deserialize_cdr(raw, "sensor_msgs/msg/PointCloud2")
    assert np.array_equal(read_points(back), points)


def test_rclpy_cloud_reads_back_exactly():
    from std_msgs.msg import Header

    from radar_diffusion_ros.ros.messages import points_to_cloud

    points = _points(11, seed=1)
    assert np.array_equal(read_points(points_to_cloud(points, Header(frame_id="radar"))), points)


def test_big_endian_float64_without_intensity_and_invalid_points():
    from types import SimpleNamespace as NS

    xyz = np.array([[1.0, 2.0, 3.0], [0.0, 0.0, 0.0], [np.nan, 1.0, 1.0], [-4.0, 5.0, 6.0]])
    data = xyz.astype(">f8").tobytes()
    fields = [NS(name=n, offset=8 * i, datatype=8, count=1) for i, n in enumerate("xyz")]
    msg = NS(fields=fields, is_bigendian=True, point_step=24, width=4, height=1, row_step=96, data=data)
    assert read_points(msg).shape == (4, 4)
    kept = read_points(msg, drop_invalid=True)
    assert np.array_equal(kept, np.array([[1, 2, 3, 0], [-4, 5, 6, 0]], dtype=np.float32))
    with pytest.raises(PointCloud2Error, match="no field 'z'"):
        read_points(NS(**{**msg.__dict__, "fields": fields[:2]}), "lidar")
    with pytest.raises(PointCloud2Error, match="fewer than"):
        read_points(NS(**{**msg.__dict__, "data": data[:50]}), "lidar")
