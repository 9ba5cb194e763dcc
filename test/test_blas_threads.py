"""The pipeline caps numpy/scipy's BLAS pools at one thread (their spinning workers slowed the inference)."""

from __future__ import annotations

import json
import subprocess
import sys

PROBE = """
import json, sys
import numpy, scipy.linalg, threadpoolctl
from radar_diffusion_ros.hardware import limit_blas_threads
threadpoolctl.threadpool_limits(2, "blas")  # as a user's setting would leave them, on any core count
before = [p["num_threads"] for p in threadpoolctl.threadpool_info() if p["user_api"] == "blas"]
warning = limit_blas_threads(1)
after = [p["num_threads"] for p in threadpoolctl.threadpool_info() if p["user_api"] == "blas"]
print(json.dumps({"before": before, "after": after, "warning": warning}))
"""

BLOCKED = """
import sys

class Blocked:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] == "threadpoolctl":
            raise ImportError("blocked in this test")
        return None

sys.meta_path.insert(0, Blocked())
from radar_diffusion_ros.hardware import limit_blas_threads
print(limit_blas_threads(1))
"""


def _run(code: str, **env) -> str:
    import os

    environment = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    environment.update(env)
    result = subprocess.run([sys.executable, "-c", code], env=environment, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr[-2000:]
    return result.stdout.strip().splitlines()[-1]


def test_blas_pools_are_capped_at_one_thread():
    probe = json.loads(_run(PROBE))
    assert probe["before"] and set(probe["before"]) == {2} and probe["warning"] is None
    assert probe["after"] == [1] * len(probe["before"])


def test_a_users_num_threads_variable_is_respected():
    probe = json.loads(_run(PROBE, OPENBLAS_NUM_THREADS="2"))
    assert probe["after"] == probe["before"] == [2] * len(probe["before"]) and probe["warning"] is None


def test_without_threadpoolctl_the_pools_stay_and_the_warning_says_how_to_fix_it():
    line = _run(BLOCKED)
    assert "pip install threadpoolctl" in line and "OPENBLAS_NUM_THREADS=1" in line
