"""The node as ROS 2 users drive it: namespaces, remapping, standard QoS overrides, one-line errors."""

from __future__ import annotations

import pytest
from node_helpers import InProcessNode, default_model, simulated_sequence
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from radar_diffusion_ros.radar.config import RadarConfig
from radar_diffusion_ros.ros.streaming import StreamClient

pytestmark = pytest.mark.ros
WAVEFORM = RadarConfig.coloradar().waveform
INPUT_QOS = "qos_overrides./dca_node/data_cube.subscription"


def test_a_namespace_moves_input_and_outputs_and_remaps_apply():
    default_model()
    node = InProcessNode(namespace="/drone1", ros_args=("-r", "cfar_points:=/elsewhere/cfar"))
    client = StreamClient(name="namespaced_client", namespace="/drone1")
    try:
        assert node.node.subscription.topic_name == "/drone1/dca_node/data_cube"
        assert node.node.cloud_publisher.topic_name == "/drone1/dense_points"
        assert node.node.rah_publisher.topic_name == "/drone1/rah_image"
        assert node.node.cfar_publisher.topic_name == "/elsewhere/cfar"
        # The namespaced QoS parameters carry the resolved name.
        names = set(node.node._parameters)
        assert "qos_overrides./drone1/dca_node/data_cube.subscription.reliability" in names
        assert "qos_overrides./drone1/dense_points.publisher.depth" in names
        client.wait_for_node(60)
        _, frames = simulated_sequence("hallway", seed=11, num_frames=3)
        stamps = client.stream([f.samples for f in frames], WAVEFORM, rate_hz=3.0)
        assert client.wait_for_clouds(3, 30), f"{len(client.collected.clouds)} of 3 clouds"
        assert sorted(c.stamp_s for c in client.collected.clouds) == pytest.approx(stamps, abs=1e-6)
    finally:
        client.close()
        node.close()


def test_default_qos_is_reliable_keep_last_2_in_and_the_standard_overrides_change_it():
    default_model()
    node = InProcessNode()
    try:
        qos = node.node.subscription.qos_profile
        assert (qos.reliability, qos.depth, qos.durability) == (
            ReliabilityPolicy.RELIABLE,
            2,
            DurabilityPolicy.VOLATILE,
        )
        assert node.node.get_parameter(f"{INPUT_QOS}.reliability").value == "reliable"
        descriptor = node.node.describe_parameter(f"{INPUT_QOS}.depth")
        assert descriptor.read_only
    finally:
        node.close()
    node = InProcessNode(
        **{
            f"{INPUT_QOS}.reliability": "best_effort",
            f"{INPUT_QOS}.depth": 5,
            "qos_overrides./dense_points.publisher.depth": 1,
        }
    )
    try:
        qos = node.node.subscription.qos_profile
        assert (qos.reliability, qos.depth) == (ReliabilityPolicy.BEST_EFFORT, 5)
        assert node.node.cloud_publisher.qos_profile.depth == 1
    finally:
        node.close()


def run_main(capfd, main, *args) -> str:
    status = main(list(args))
    err = capfd.readouterr().err
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith("[")]  # rcl's own log lines
    assert status == 1, err
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.mark.parametrize(
    "yaml_line, expected",
    [
        ("threshold: high", "threshold"),
        ("threads: 0", "threads"),
        ("coupling_calib: /no/such/file.txt", "/no/such/file.txt"),
        ("input_topic: /radar/in", "input_topic was removed: remap the input topic instead"),
        ("diagnostics_rate_hz: 2.0", "use diagnostics_period_s"),
        (
            "qos_overrides:\n      /dca_node/data_cube:\n        subscription:\n          depth: 0",
            "depth must be in 1..100",
        ),
        (
            "qos_overrides:\n      /dca_node/data_cube:\n        subscription:\n          reliability: sometimes",
            "reliability",
        ),
    ],
)
def test_bad_parameters_file_values_end_the_node_with_one_line(tmp_path, capfd, yaml_line, expected):
    from radar_diffusion_ros.ros.node import main

    default_model()
    params = tmp_path / "bad.yaml"
    params.write_text(f"radar_diffusion_node:\n  ros__parameters:\n    {yaml_line}\n")
    line = run_main(capfd, main, "radar_diffusion_node", "--ros-args", "--params-file", str(params))
    assert line.startswith("radar_diffusion_node: error: ") and expected in line, line


def test_unreadable_parameters_file_and_bad_ros_args_end_in_one_line(tmp_path, capfd):
    from radar_diffusion_ros.ros.bridge import main as bridge_main
    from radar_diffusion_ros.ros.node import main

    line = run_main(capfd, main, "radar_diffusion_node", "--ros-args", "--params-file", str(tmp_path / "none.yaml"))
    assert line.startswith("radar_diffusion_node: error: ") and "none.yaml" in line, line
    line = run_main(capfd, bridge_main, "dca1000_bridge", "--ros-args", "-p", "qos_depth:=0")
    assert line.startswith("dca1000_bridge: error: parameter qos_depth was removed"), line
    line = run_main(capfd, bridge_main, "dca1000_bridge", "--ros-args", "-p", "host_ip:=300.1.1.1")
    assert line == "dca1000_bridge: error: host_ip: '300.1.1.1' is not an IPv4 address", line


def test_parameter_table_validates_descriptors_and_settings():
    from radar_diffusion_ros.ros.parameters import NODE_PARAMETERS, ParameterTable, Settings, Spec

    table = ParameterTable([Spec("mounting", "upright", "how the radar is mounted", choices=("upright", "flipped"))])
    assert table.validate("mounting", "flipped") is None
    assert "not one of upright, flipped" in table.validate("mounting", "sideways")
    descriptor = table["mounting"].descriptor()
    assert descriptor.read_only and "upright, flipped" in descriptor.additional_constraints
    threads = NODE_PARAMETERS["threads"].descriptor()
    assert (threads.integer_range[0].from_value, threads.integer_range[0].to_value) == (1, 64)
    settings = Settings({"a": 1})
    assert settings.a == 1
    with pytest.raises(AttributeError):
        settings.a = 2
