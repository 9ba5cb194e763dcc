"""`radar-diffusion soak`: frames through the running node, malformed ones mixed in, the report it writes."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from node_helpers import export_tiny_model

from radar_diffusion_ros.ros.streaming import local_ros_environment

pytestmark = pytest.mark.ros


def test_soak_counts_every_cloud_and_the_rejected_malformed_frames(tmp_path):
    model = export_tiny_model(tmp_path / "tiny.onnx")
    out = tmp_path / "soak"
    command = [sys.executable, "-m", "radar_diffusion_ros.cli", "soak", "--frames", "40", "--warmup", "5"]
    command += ["--bad-every", "10", "--model", str(model), "--out", str(out)]
    result = subprocess.run(command, env=local_ros_environment(), capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert "soak: PASS" in result.stdout
    report = json.loads((out / "soak.json").read_text())
    assert report["frames_sent"] == 45 and report["clouds_received"] == 45 and report["frames_lost"] == 0
    assert not report["crashed"] and report["malformed_frames_sent"] == 4
    assert int(report["node_frames_rejected"]) == 4 and int(report["node_frames_processed"]) == 45
    assert report["memory_growth_mb_after_warmup"] is not None
    assert (out / "soak_rss.png").stat().st_size > 1000
