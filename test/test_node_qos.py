"""Input QoS: the default (reliable keep-last 2) and the shipped Fast DDS profile for best effort."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from node_helpers import default_model, simulated_sequence

from radar_diffusion_ros.ros.streaming import NodeProcess, StreamClient, local_ros_environment

pytestmark = pytest.mark.ros
PROFILE = Path(__file__).resolve().parents[1] / "config" / "fastdds_large_frames.xml"
# The standard QoS override parameter (rclpy QoSOverridingOptions) of the node's input.
INPUT_RELIABILITY = "qos_overrides./dca_node/data_cube.subscription.reliability"

PUBLISHER = textwrap.dedent(
    """
    import sys, time, numpy as np, rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from dca1000_device.msg import RadarCubeMsg
    from std_msgs.msg import Header
    from radar_diffusion_ros.radar.config import RadarConfig
    from radar_diffusion_ros.ros.messages import radar_cube_msg, seconds_to_stamp

    frames = np.load(sys.argv[1])
    reliability = ReliabilityPolicy.BEST_EFFORT if sys.argv[2] == "best_effort" else ReliabilityPolicy.RELIABLE
    rclpy.init()
    node = rclpy.create_node("third_party_radar_driver")
    publisher = node.create_publisher(RadarCubeMsg, "/dca_node/data_cube", QoSProfile(depth=2, reliability=reliability))
    deadline = time.time() + 60
    while publisher.get_subscription_count() == 0 and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)
    waveform = RadarConfig.coloradar().waveform
    for i in range(int(sys.argv[3])):
        publisher.publish(radar_cube_msg(frames[i % len(frames)], waveform, Header(stamp=seconds_to_stamp(time.time()), frame_id="radar")))
        time.sleep(0.25)
    time.sleep(1.0)
    """
)


@pytest.fixture(scope="module")
def frames_file(tmp_path_factory):
    import numpy as np

    _, frames = simulated_sequence("lab", seed=3, num_frames=4)
    path = tmp_path_factory.mktemp("qos") / "frames.npy"
    np.save(path, np.stack([f.samples for f in frames]))
    return path


def run_case(frames_file, tmp_path, reliability: str, profile: bool, count: int = 8) -> int:
    """Frames published by a separate process with ``reliability`` -> clouds from the node."""
    env_extra = {"FASTRTPS_DEFAULT_PROFILES_FILE": str(PROFILE)} if profile else {}
    saved = {k: os.environ.get(k) for k in env_extra}
    os.environ.update(env_extra)
    try:
        node = NodeProcess({INPUT_RELIABILITY: reliability}, log_path=tmp_path / f"node_{reliability}_{profile}.log")
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
    client = StreamClient(name=f"qos_probe_{reliability}_{int(profile)}")
    try:
        client.wait_for_node(120, node)
        script = tmp_path / "publisher.py"
        script.write_text(PUBLISHER)
        env = {**local_ros_environment(), **env_extra}
        subprocess.run(
            [sys.executable, str(script), str(frames_file), reliability, str(count)], env=env, check=True, timeout=120
        )
        client.wait_for_clouds(count, 10)
        time.sleep(0.5)
        return len(client.collected.clouds)
    finally:
        client.close()
        node.stop()


def test_default_qos_delivers_every_frame_of_a_reliable_publisher(frames_file, tmp_path):
    default_model()
    os.environ.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)  # restored by conftest
    assert run_case(frames_file, tmp_path, "reliable", profile=False) == 8
    # The node (like every publisher of this package) applied the shipped profile by itself.
    log = (tmp_path / "node_reliable_False.log").read_text()
    assert "Fast DDS profile for large frames: " in log and "fastdds_large_frames.xml" in log, log


def test_best_effort_with_the_shipped_fast_dds_profile_delivers_every_frame(frames_file, tmp_path):
    default_model()
    assert PROFILE.is_file()
    assert run_case(frames_file, tmp_path, "best_effort", profile=True) == 8
