"""Paths of the files installed with the package (calibration, configuration, default model)."""

from __future__ import annotations

from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
CALIB_DIR = PACKAGE_DIR / "calib"
COLORADAR_SINGLE_CHIP_DIR = CALIB_DIR / "coloradar" / "single_chip"
COLORADAR_TRANSFORMS_DIR = CALIB_DIR / "coloradar" / "transforms"

DEFAULT_WAVEFORM_CFG = COLORADAR_SINGLE_CHIP_DIR / "waveform_cfg.txt"
DEFAULT_ANTENNA_CFG = COLORADAR_SINGLE_CHIP_DIR / "antenna_cfg.txt"
DEFAULT_COUPLING_CALIB = COLORADAR_SINGLE_CHIP_DIR / "coupling_calib.txt"
EXAMPLE_TI_CFG = CALIB_DIR / "ti" / "xwr18xx_range_example.cfg"
# The ColoRadar waveform as a mmWave CLI configuration (the default model was trained on it).
COLORADAR_TI_CFG = CALIB_DIR / "ti" / "awr1843_coloradar.cfg"

# Copies of the message definitions (interfaces/dca1000_device/msg), for rosbags typestores.
MESSAGE_DEFINITIONS_DIR = PACKAGE_DIR / "interfaces"

MODELS_DIR = PACKAGE_DIR / "models"
DEFAULT_MODEL = MODELS_DIR / "default_cd.onnx"
DEFAULT_TEACHER_MODEL = MODELS_DIR / "default_edm.onnx"


def share_dir() -> Path | None:
    """The package's ``share/`` directory in a ROS install, if ament_index knows it."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:
        return None
    try:
        return Path(get_package_share_directory("radar_diffusion_ros"))
    except (PackageNotFoundError, ValueError, KeyError):
        return None
