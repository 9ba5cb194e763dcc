"""ament_python package radar_diffusion_ros (also pip-installable into a virtual environment)."""

from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "radar_diffusion_ros"
HERE = Path(__file__).resolve().parent


def files(pattern: str) -> list[str]:
    return sorted(p for p in glob(pattern, root_dir=HERE) if (HERE / p).is_file())


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={
        PACKAGE: [
            "calib/*.md",
            "calib/coloradar/single_chip/*.txt",
            "calib/coloradar/transforms/*.txt",
            "calib/ti/*.cfg",
            "interfaces/*/msg/*.msg",
            "models/*.onnx",
            "models/*.md",
            "models/*.json",
        ]
    },
    # The models and calibration are package data (resources.py finds them next to the code), installed once.
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", files("config/*")),
        (f"share/{PACKAGE}/launch", files("launch/*.py")),
        (f"share/{PACKAGE}/calib", files(f"{PACKAGE}/calib/coloradar/single_chip/*.txt")),
    ],
    install_requires=["setuptools"],
    # colcon test runs pytest (not unittest) for packages that declare it here, as ROS's templates do.
    extras_require={"test": ["pytest"]},
    zip_safe=False,
    maintainer="radar_diffusion_ros maintainers",
    maintainer_email="maintainers@radar-diffusion-ros.dev",
    description="Dense radar point clouds from a single-chip mmWave radar with a one-step diffusion model.",
    license="BSD-3-Clause",
    entry_points={
        "console_scripts": [
            f"radar_diffusion_node = {PACKAGE}.ros.node:main",
            f"dca1000_bridge = {PACKAGE}.ros.bridge:main",
            f"bag_replay = {PACKAGE}.ros.bag_replay:main",
            f"radar-diffusion = {PACKAGE}.cli:main",
        ],
    },
)
