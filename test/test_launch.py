"""The launch file and parameter files against the nodes' parameter tables (no `launch` needed)."""

from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

import pytest
import yaml

from radar_diffusion_ros.geometry import TransformError, load_coloradar_transform
from radar_diffusion_ros.ros.bridge_parameters import BRIDGE_PARAMETERS
from radar_diffusion_ros.ros.node_parameters import NODE_DYNAMIC, NODE_INPUT_TOPIC, NODE_OUTPUT_TOPICS, NODE_PARAMETERS
from radar_diffusion_ros.ros.static_tf import COLORADAR_RADAR_EXTRINSICS, static_transform_arguments

ROOT = Path(__file__).resolve().parents[1]
LAUNCH_FILE = ROOT / "launch" / "radar_diffusion.launch.py"
ARGUMENTS = {
    "namespace",
    "use_sim_time",
    "params_file",
    "with_bridge",
    "bridge_params_file",
    "input_topic",
    "radar_tf",
    "base_frame",
    "radar_frame",
}
ROS_PARAMETERS = {"use_sim_time"}  # rclpy's own


def calls(tree: ast.AST, name: str) -> list[ast.Call]:
    return [
        node
        for node in ast.walk(tree)
        if isinstance(node, ast.Call) and getattr(node.func, "id", getattr(node.func, "attr", None)) == name
    ]


def string_args(nodes: list[ast.Call]) -> list[str]:
    return [n.args[0].value for n in nodes if n.args and isinstance(n.args[0], ast.Constant)]


def test_launch_arguments_are_declared_and_used():
    tree = ast.parse(LAUNCH_FILE.read_text())
    declared = string_args(calls(tree, "DeclareLaunchArgument"))
    assert set(declared) == ARGUMENTS and len(declared) == len(ARGUMENTS)
    assert set(string_args(calls(tree, "LaunchConfiguration"))) == ARGUMENTS


def test_launch_file_passes_only_declared_node_parameters_and_remaps_the_node_input():
    tree = ast.parse(LAUNCH_FILE.read_text())
    keys = {
        key.value
        for node in ast.walk(tree)
        if isinstance(node, ast.Dict)
        for key in node.keys
        if isinstance(key, ast.Constant)
    }
    known = set(NODE_PARAMETERS.names()) | set(BRIDGE_PARAMETERS.names()) | set(NODE_DYNAMIC) | ROS_PARAMETERS
    assert keys and keys <= known, keys - known
    assert "frame_id" in BRIDGE_PARAMETERS  # radar_frame sets the bridge's frame_id
    constants = {
        target.id: node.value.value
        for node in tree.body
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Constant)
        for target in node.targets
    }
    assert constants["NODE_INPUT_TOPIC"] == NODE_INPUT_TOPIC
    executables = {
        kw.value.value
        for call in calls(tree, "Node")
        for kw in call.keywords
        if kw.arg == "executable" and isinstance(kw.value, ast.Constant)
    }
    assert executables == {"radar_diffusion_node", "dca1000_bridge", "static_transform_publisher"}


def test_launch_file_names_the_outputs_the_node_publishes():
    text = LAUNCH_FILE.read_text()
    for key in ("cloud", "scan"):
        assert f"/<ns>/{NODE_OUTPUT_TOPICS[key]}" in text and f" /{NODE_OUTPUT_TOPICS[key]}" in text, key


def flatten(values: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in values.items():
        if isinstance(value, dict):
            out.update(flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def test_shipped_node_parameters_are_declared_with_the_right_types():
    values = yaml.safe_load((ROOT / "config" / "radar_diffusion.yaml").read_text())["/**"]["ros__parameters"]
    qos = {k: v for k, v in flatten(values).items() if k.startswith("qos_overrides.")}
    plain = {k: v for k, v in values.items() if k != "qos_overrides"}
    for name, value in plain.items():
        if name in NODE_DYNAMIC:
            continue
        assert name in NODE_PARAMETERS, name
        assert type(value) is type(NODE_PARAMETERS[name].default), name
        assert NODE_PARAMETERS.validate(name, value) is None, name
    assert set(plain) - set(NODE_PARAMETERS.names()) <= set(NODE_DYNAMIC)
    assert not set(plain) & set(NODE_PARAMETERS.retired)
    topics = {"/" + NODE_INPUT_TOPIC: "subscription", **{"/" + t: "publisher" for t in NODE_OUTPUT_TOPICS.values()}}
    for key in qos:
        _, rest = key.split(".", 1)
        topic, entity, policy = rest.rsplit(".", 2)
        assert topics.get(topic) == entity, key
        assert policy in ("reliability", "depth", "history", "durability"), key
    assert qos["qos_overrides./dca_node/data_cube.subscription.reliability"] == "reliable"
    assert qos["qos_overrides./dca_node/data_cube.subscription.depth"] == 2


def test_radar_transform_comes_from_the_coloradar_extrinsics_or_is_off(tmp_path):
    arguments = static_transform_arguments("coloradar", "base_link", "radar")
    flags = dict(zip(arguments[::2], arguments[1::2]))
    transform = load_coloradar_transform(COLORADAR_RADAR_EXTRINSICS)
    got = [float(flags[f"--{k}"]) for k in ("x", "y", "z")] + [float(flags[f"--q{k}"]) for k in "xyzw"]
    assert got == pytest.approx([*transform.translation, *transform.quaternion], abs=1e-9)
    assert got[:3] == pytest.approx([-0.145, 0.09, -0.025])  # calib/coloradar/transforms/base_to_single_chip.txt
    assert (flags["--frame-id"], flags["--child-frame-id"]) == ("base_link", "radar")
    assert static_transform_arguments("off", "base_link", "radar") is None
    mine = tmp_path / "base_to_radar.txt"
    mine.write_text("1 2 3\n0 0 0 1\n")
    assert static_transform_arguments(str(mine), "b", "r")[:6] == ["--x", "1", "--y", "2", "--z", "3"]
    with pytest.raises(TransformError, match="not found"):
        static_transform_arguments(str(tmp_path / "missing.txt"), "b", "r")


def test_launch_description_builds_where_launch_is_installed():
    """Full ROS 2 installs have `launch`; this venv (PyPI wheels) does not, so here it is reported as skipped."""
    pytest.importorskip("launch_ros", reason="launch/launch_ros are not on PyPI; checked in a full ROS 2 install")
    spec = importlib.util.spec_from_file_location("radar_diffusion_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    from launch.actions import DeclareLaunchArgument

    description = module.generate_launch_description()
    names = {e.name for e in description.entities if isinstance(e, DeclareLaunchArgument)}
    assert names == ARGUMENTS
