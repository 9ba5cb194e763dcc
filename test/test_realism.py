"""Simulated frames through the RAH and OS-CFAR: the paper's sparsity and angular smearing, and the report."""

import json

import numpy as np
import pytest

from radar_diffusion_ros.cli import main
from radar_diffusion_ros.data.frames import PrepareOptions
from radar_diffusion_ros.eval.realism import half_power_widths_deg, pixel_auc, realism_report, structure_widths_deg
from radar_diffusion_ros.sim.sources import SimulationPlan, simulate_dataset


@pytest.fixture(scope="module")
def hallway(tmp_path_factory):
    root = tmp_path_factory.mktemp("realism") / "dataset"
    plan = SimulationPlan(kinds=("hallway",), sequences_per_kind=2, frames_per_sequence=6, seed=5, test_fraction=0.5)
    simulate_dataset(
        root, plan, PrepareOptions(workers=1, progress=False, preview=False, store_adc="test", adc_stride=1)
    )
    return root


def test_os_cfar_on_simulated_hallways_is_sparse_and_smeared(hallway, tmp_path):
    report = realism_report(hallway, tmp_path / "report", progress=False)
    scene = report["scenes"]["hallway"]
    assert scene["frames"] == 6 and scene["paper_scene"] == "Ec Hallways"
    # Sparse: a few hundred radar points per frame where the LiDAR has thousands.
    assert scene["os_cfar_points_per_frame"] < 0.1 * scene["lidar_points_per_frame"]
    # Smeared: returns are wider than the array's resolution and far wider than LiDAR structures.
    assert scene["rah_half_power_width_deg"] > report["array_rayleigh_resolution_deg"]
    assert scene["rah_half_power_width_deg"] > 3 * scene["bev_structure_width_deg"]
    # OS-CFAR is a poor BEV predictor (the paper's point), yet it finds the structure at all.
    sim = scene["simulated_os_cfar"]
    assert 0.02 < sim["f_score"] < 0.5 and 0.2 < sim["chamfer_m"] < 5.0
    paper = scene["paper_os_cfar"]
    assert paper == {"chamfer_m": 2.836, "hausdorff_m": 10.372, "f_score": 0.128}
    # Also scored against the target the paper's code built (no extrinsic: the LiDAR's rear half).
    wrong = scene["os_cfar_vs_target_without_extrinsic"]
    assert np.isfinite(wrong["chamfer_m"]) and wrong["f_score"] < 0.5
    # Learnable: the RAH's pixels carry the BEV target's structure.
    assert scene["rah_bev_pixel_auc"] > 0.7
    for name in ("realism.md", "realism.json", "realism.png", "table.md", "chamfer_cdf.png"):
        assert (tmp_path / "report" / name).stat().st_size > 100
    assert json.loads((tmp_path / "report" / "realism.json").read_text())["scenes"]["hallway"]["frames"] == 6


def test_width_measures():
    row = np.full(128, 1.0)
    row[60:70] = 1000.0
    row[70] = 400.0
    assert half_power_widths_deg(row[None, :], 1.5) == [15.0]
    assert half_power_widths_deg(np.ones((2, 128)), 1.5) == []  # nothing 15 dB above the median
    bev = np.zeros((3, 10))
    bev[0, 2:5] = 1
    bev[2, [1, 7, 8]] = 1
    assert structure_widths_deg(bev, 2.0) == [6.0, 2.0, 4.0]
    assert pixel_auc([0.1, 0.9, 0.2, 0.8], [0, 1, 0, 1]) == 1.0
    assert pixel_auc([0.5, 0.5], [0, 1]) == 0.5


def test_cli_realism_reports_and_names_bad_input(hallway, tmp_path, capsys):
    assert main(["realism", str(hallway), "--out", str(tmp_path / "r"), "--quiet"]) == 0
    assert "Ec Hallways" in capsys.readouterr().out
    assert main(["realism", str(hallway), "--split", "train", "--out", str(tmp_path / "r2"), "--quiet"]) == 2
    assert "ADC" in capsys.readouterr().err
    assert main(["realism", str(tmp_path / "none"), "--quiet"]) == 2
    assert "dataset.json" in capsys.readouterr().err
