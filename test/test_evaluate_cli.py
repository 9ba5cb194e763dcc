"""`radar-diffusion evaluate` on a small simulated dataset: OS-CFAR tuned on train, models on test, the report files."""

import csv
import json

import pytest
from node_helpers import export_tiny_model

from radar_diffusion_ros.cli import main
from radar_diffusion_ros.data.prepare import PrepareOptions, SimulationPlan, simulate_dataset
from radar_diffusion_ros.eval.evaluate import PAPER_TABLE_I


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("evaluate") / "dataset"
    plan = SimulationPlan(kinds=("lab",), sequences_per_kind=2, frames_per_sequence=4, seed=7, test_fraction=0.5)
    simulate_dataset(
        root, plan, PrepareOptions(workers=1, progress=False, preview=False, store_adc="all", adc_stride=2)
    )
    return root


def test_evaluate_writes_the_table_csvs_and_cdf_with_tuned_cfar_and_k_samples(dataset, tmp_path, capsys):
    model = export_tiny_model(tmp_path / "tiny.onnx")
    out = tmp_path / "report"
    args = ["evaluate", "--dataset", str(dataset), "--model", str(model), "--no-teacher", "--quiet"]
    assert main([*args, "--tune-frames", "2", "--num-samples", "3", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "OS-CFAR tuned on 2 training frames" in printed
    summary = json.loads((out / "summary.json").read_text())
    methods = set(summary["summary"])
    assert methods == {"OS-CFAR", "CD (1 step)", "CD (1 step, mean of 3)"}
    tuning = summary["cfar"]["tuning"]
    assert tuning["split"] == "train" and tuning["frames"] == 2 and len(tuning["candidates"]) >= 20
    table = (out / "table.md").read_text()
    # The paper's published numbers stand next to ours.
    lab_cfar = PAPER_TABLE_I["Arpg Lab"]["OS-CFAR"]
    assert "CD (1 step, mean of 3)" in table and f"{lab_cfar[0]:.3f}" in table
    with (out / "frames.csv").open() as f:
        rows = list(csv.DictReader(f))
    # Frames with stored ADC only (every 2nd), the same frames for every method.
    per_method = {m: [r for r in rows if r["method"] == m] for m in methods}
    assert {len(v) for v in per_method.values()} == {2}
    assert (out / "table.csv").stat().st_size > 0 and (out / "chamfer_cdf.png").stat().st_size > 1000


def test_evaluate_rejects_bad_arguments_with_a_message(dataset, tmp_path, capsys):
    model = export_tiny_model(tmp_path / "tiny.onnx")
    args = ["evaluate", "--dataset", str(dataset), "--model", str(model), "--no-teacher", "--quiet"]
    assert main([*args, "--num-samples", "0", "--out", str(tmp_path / "a")]) == 2
    assert "--num-samples" in capsys.readouterr().err
    assert main(["evaluate", "--dataset", str(tmp_path / "missing"), "--out", str(tmp_path / "b"), "--quiet"]) == 2
    assert "missing" in capsys.readouterr().err
