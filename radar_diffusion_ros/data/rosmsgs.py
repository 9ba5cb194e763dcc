"""rosbags typestores (ROS 1 Noetic, ROS 2 Jazzy) with the dca1000_device messages registered.

The definitions are read from the package's copies of ``interfaces/dca1000_device/msg/*.msg``
(``radar_diffusion_ros/interfaces``), so bags written here carry exactly the ROS 1 md5sum and
ROS 2 type hash of the real message. ROS 1's store lacks ``tf2_msgs/TFMessage``; its packaged
definition is registered too. Everyone reading or writing bags gets the stores from here.
"""

from __future__ import annotations

import functools

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from .. import resources

RADAR_CUBE_MSG = "dca1000_device/msg/RadarCubeMsg"
MIMO_MSG = "dca1000_device/msg/MimoMsg"
POINT_CLOUD2_MSG = "sensor_msgs/msg/PointCloud2"
ODOMETRY_MSG = "nav_msgs/msg/Odometry"
TF_MESSAGE_MSG = "tf2_msgs/msg/TFMessage"

RADAR_CUBE_TOPIC = "/dca_node/data_cube"
LIDAR_TOPIC = "/os1_cloud_node/points"
GROUND_TRUTH_TOPIC = "/lidar_ground_truth"
TF_TOPIC = "/tf"

_PACKAGED = {
    RADAR_CUBE_MSG: "dca1000_device/msg/RadarCubeMsg.msg",
    MIMO_MSG: "dca1000_device/msg/MimoMsg.msg",
    TF_MESSAGE_MSG: "tf2_msgs/msg/TFMessage.msg",
}


def message_definition(msgtype: str) -> str:
    """The packaged ``.msg`` text of a dca1000_device (or tf2_msgs) message."""
    return (resources.MESSAGE_DEFINITIONS_DIR / _PACKAGED[msgtype]).read_text(encoding="utf-8")


def _store(store: Stores):
    typestore = get_typestore(store)
    types = {}
    for msgtype in _PACKAGED:
        if msgtype not in typestore.types:
            types.update(get_types_from_msg(message_definition(msgtype), msgtype))
    typestore.register(types)
    return typestore


@functools.cache
def ros1_typestore():
    """ROS 1 Noetic store (std_msgs/Header with ``seq``) plus dca1000_device and tf2_msgs."""
    return _store(Stores.ROS1_NOETIC)


@functools.cache
def ros2_typestore():
    """ROS 2 Jazzy store plus dca1000_device."""
    return _store(Stores.ROS2_JAZZY)
