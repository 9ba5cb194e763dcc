"""The shipped Fast DDS profile for 786 KB radar frames, applied by the package's own processes.

With Fast DDS's default transports a RadarCubeMsg does not fit the shared-memory segment and is
cut into 64 KB fragments; a reliable frame then takes ~14 ms from publish to callback on one host,
a best-effort one is often lost. With ``config/fastdds_large_frames.xml`` (16 MB segment, 4 MB
messages) a frame goes whole through shared memory in ~3 ms (``radar-diffusion benchmark-node``
shows it as the node's "transport" stage). The *publisher's* profile is what counts.

Every entry point of this package (radar_diffusion_node, dca1000_bridge, bag_replay and the
``radar-diffusion`` commands that publish frames) calls :func:`apply_large_frame_profile` before
``rclpy.init``. It never overrides a choice the user made:

* ``FASTRTPS_DEFAULT_PROFILES_FILE`` or ``FASTDDS_DEFAULT_PROFILES_FILE`` already set: kept;
* ``RMW_IMPLEMENTATION`` other than ``rmw_fastrtps_cpp``: nothing to do;
* ``RADAR_DIFFUSION_FASTDDS_PROFILE=none``: Fast DDS's defaults; ``=<path>``: that profile.

The profile keeps the same transports as Fast DDS's defaults (shared memory and UDPv4), so it
reaches exactly the same peers; ``ROS_AUTOMATIC_DISCOVERY_RANGE`` still applies.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping
from pathlib import Path

PROFILE_NAME = "fastdds_large_frames.xml"
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
CHOICE_VARIABLE = "RADAR_DIFFUSION_FASTDDS_PROFILE"


def large_frame_profile() -> Path | None:
    """The installed config/fastdds_large_frames.xml (share/ of a ROS install or the venv), else the source tree's."""
    from ..resources import config_file

    return config_file(PROFILE_NAME)


def apply_large_frame_profile(environ: MutableMapping[str, str] | None = None) -> Path | None:
    """Point Fast DDS at the large-frame profile unless the user chose otherwise; returns the profile used.

    Must run before the process's first ``rclpy.init`` (Fast DDS reads the variable once).
    """
    environ = os.environ if environ is None else environ
    if any(environ.get(name) for name in PROFILE_VARIABLES):
        return None
    if environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp") not in ("", "rmw_fastrtps_cpp"):
        return None
    choice = environ.get(CHOICE_VARIABLE, "").strip()
    if choice.lower() == "none":
        return None
    if choice:
        profile = Path(choice).expanduser()
        if not profile.is_file():
            raise FileNotFoundError(f"{CHOICE_VARIABLE}={choice}: no such Fast DDS profile")
    else:
        profile = large_frame_profile()
        if profile is None:
            return None
    environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)
    return profile
