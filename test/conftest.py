"""Test-wide settings: ROS stays on this host, on a domain of this run's own."""

import os
import random

import pytest

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_STATIC_PEERS", None)
if "ROS_DOMAIN_ID" not in os.environ:
    os.environ["ROS_DOMAIN_ID"] = str(random.Random(os.getpid()).randint(1, 100))


@pytest.fixture(autouse=True)
def _restore_fast_dds_profile_variable():
    """Entry points called in process set FASTRTPS_DEFAULT_PROFILES_FILE; keep it from leaking into later tests."""
    saved = os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE")
    yield
    if saved is None:
        os.environ.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)
    else:
        os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = saved
