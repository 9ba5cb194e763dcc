"""The package installs as ROS users expect: a wheel with its data, and a colcon workspace build."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_package_xml_declares_format_3_ament_python_and_dependencies():
    import xml.etree.ElementTree as ET

    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.get("format") == "3" and root.findtext("name") == "radar_diffusion_ros"
    assert root.find("export/build_type").text == "ament_python"
    depends = {e.text for e in root if e.tag.endswith("depend")}
    for name in (
        "rclpy",
        "std_msgs",
        "sensor_msgs",
        "diagnostic_msgs",
        "builtin_interfaces",
        "dca1000_device",
        "python3-numpy",
    ):
        assert name in depends, name
    assert any("onnxruntime" in d for d in depends)
    assert (ROOT / "resource" / "radar_diffusion_ros").is_file()
    assert "install_scripts=$base/lib/radar_diffusion_ros" in (ROOT / "setup.cfg").read_text()


def test_launch_file_is_valid_python_with_a_launch_description():
    import ast

    tree = ast.parse((ROOT / "launch" / "radar_diffusion.launch.py").read_text())
    assert any(isinstance(n, ast.FunctionDef) and n.name == "generate_launch_description" for n in tree.body)


@pytest.mark.slow
def test_wheel_carries_calibration_messages_models_and_entry_points(tmp_path):
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(tmp_path),
            str(ROOT),
        ],
        check=True,
        capture_output=True,
        timeout=300,
    )
    (wheel,) = tmp_path.glob("radar_diffusion_ros-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for path in (
        "radar_diffusion_ros/calib/coloradar/single_chip/coupling_calib.txt",
        "radar_diffusion_ros/calib/coloradar/transforms/base_to_lidar.txt",
        "radar_diffusion_ros/calib/ti/xwr18xx_range_example.cfg",
        "radar_diffusion_ros/calib/SOURCES.md",
        "radar_diffusion_ros/interfaces/dca1000_device/msg/RadarCubeMsg.msg",
        "radar_diffusion_ros/models/default_cd.onnx",
        "radar_diffusion_ros/models/default_edm.onnx",
        "radar_diffusion_ros/models/MODEL_CARD.md",
    ):
        assert path in names, path
    data = {n for n in names if ".data/data/share/" in n}
    assert any(n.endswith("share/radar_diffusion_ros/config/radar_diffusion.yaml") for n in data)
    assert any(n.endswith("share/radar_diffusion_ros/launch/radar_diffusion.launch.py") for n in data)
    assert any(n.endswith("share/ament_index/resource_index/packages/radar_diffusion_ros") for n in data)
    entry_points = next(n for n in names if n.endswith("entry_points.txt"))
    text = zipfile.ZipFile(wheel).read(entry_points).decode()
    for script in ("radar_diffusion_node", "dca1000_bridge", "bag_replay", "radar-diffusion"):
        assert f"{script} =" in text


@pytest.mark.slow
def test_colcon_builds_the_workspace(tmp_path):
    """colcon build of dca1000_device (ament_cmake) and radar_diffusion_ros (ament_python).

    Against this venv's ROS wheels, so the venv's CMake fix-up is passed in --cmake-args; in a full
    ROS install the same command needs no --cmake-args.
    """
    colcon = shutil.which("colcon", path=str(Path(sys.executable).parent))
    if colcon is None:
        pytest.fail("colcon is not installed (it is in requirements-dev.txt; run scripts/setup_venv.sh)")
    src = tmp_path / "src" / "radar_diffusion_ros"
    src.parent.mkdir(parents=True)
    files = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z"], capture_output=True, check=True).stdout.split(
        b"\0"
    )
    for name in filter(None, files):
        target = src / name.decode()
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name.decode(), target)
    prefix = sys.prefix
    import numpy

    env = dict(os.environ, AMENT_PREFIX_PATH=prefix, CMAKE_PREFIX_PATH=prefix)
    command = [
        colcon,
        "build",
        "--base-paths",
        "src/radar_diffusion_ros",
        "src/radar_diffusion_ros/interfaces",
        "--cmake-args",
        f"-DPython3_EXECUTABLE={sys.executable}",
        "-DBUILD_TESTING=OFF",
        f"-DCMAKE_PROJECT_INCLUDE={src / 'interfaces/cmake/venv_python_include_fixup.cmake'}",
        f"-DRDR_PYTHON_INCLUDE_DIR={sysconfig.get_paths()['include']}",
        f"-DRDR_NUMPY_INCLUDE_DIR={numpy.get_include()}",
    ]
    result = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=1200)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    install = tmp_path / "install"
    for script in ("radar_diffusion_node", "dca1000_bridge", "bag_replay", "radar-diffusion"):
        assert (install / "radar_diffusion_ros" / "lib" / "radar_diffusion_ros" / script).is_file(), script
    share = install / "radar_diffusion_ros" / "share" / "radar_diffusion_ros"
    for path in (
        "package.xml",
        "config/radar_diffusion.yaml",
        "config/fastdds_large_frames.xml",
        "launch/radar_diffusion.launch.py",
        "models/default_cd.onnx",
    ):
        assert (share / path).is_file(), path
    site = next((install / "dca1000_device" / "lib").glob("python3*/site-packages"))
    check = subprocess.run(
        [sys.executable, "-c", "from dca1000_device.msg import RadarCubeMsg; print(RadarCubeMsg.__module__)"],
        env=dict(
            env,
            PYTHONPATH=str(site),
            LD_LIBRARY_PATH=f"{install / 'dca1000_device' / 'lib'}:{os.environ.get('LD_LIBRARY_PATH', '')}",
        ),
        capture_output=True,
        text=True,
    )
    assert (
        check.returncode == 0
        and str(site)
        in subprocess.run(
            [sys.executable, "-c", "import dca1000_device, sys; print(dca1000_device.__file__)"],
            env=dict(env, PYTHONPATH=str(site)),
            capture_output=True,
            text=True,
        ).stdout
    ), check.stderr
