"""The GPU recipe's CPU path at a tiny size (no GPU here), its step sizing and its output limits."""

from __future__ import annotations

import json

import onnxruntime as ort
import pytest

from radar_diffusion_ros.cli import main as cli_main
from radar_diffusion_ros.gpu_recipe import (
    MAX_OUTPUT_BYTES,
    OUTPUT_FILES,
    GPURecipeError,
    check_outputs,
    steps_for,
)
from radar_diffusion_ros.model.runner import read_metadata


def test_steps_fit_the_budget():
    assert steps_for(100.0, 0.5) == 180  # 90 % of the budget
    assert steps_for(1.0, 5.0) == 1  # at least one step
    assert steps_for(100.0, 0.5, max_steps=7) == 7


def test_outputs_that_cannot_come_back_fail_clearly(tmp_path):
    for i in range(3):
        (tmp_path / f"f{i}.txt").write_text("x")
    assert [f["name"] for f in check_outputs(tmp_path)] == ["f0.txt", "f1.txt", "f2.txt"]
    with open(tmp_path / "big.onnx", "wb") as stream:
        stream.truncate(MAX_OUTPUT_BYTES + 1)
    with pytest.raises(GPURecipeError, match=r"big.onnx has 16.0 MiB"):
        check_outputs(tmp_path)
    (tmp_path / "big.onnx").unlink()
    for i in range(3, 9):
        (tmp_path / f"f{i}.txt").write_text("x")
    with pytest.raises(GPURecipeError, match="9 files"):
        check_outputs(tmp_path)


def test_a_budget_without_room_for_training_is_refused(tmp_path, capsys):
    assert cli_main(["gpu-recipe", "--out", str(tmp_path), "--budget-s", "10", "--reserve-s", "20"]) == 2
    assert "leaves nothing of budget_s" in capsys.readouterr().err


@pytest.mark.slow
def test_recipe_runs_end_to_end_on_a_cpu_at_a_tiny_size(tmp_path, capsys):
    """Simulate, time, train, distil, export, evaluate (Heun-40 teacher), card: all from one command."""
    out = tmp_path / "recipe"
    args = ["gpu-recipe", "--out", str(out), "--sequences", "2", "--frames", "4", "--scenes", "hallway"]
    args += ["--batch-size", "2", "--budget-s", "600", "--reserve-s", "60", "--max-steps", "2", "--eval-stride", "1"]
    args += ["--threshold-frames", "4", "--provider-repeats", "1", "--device", "cpu", "--precision", "bf16"]
    assert cli_main(args) == 0, capsys.readouterr().err
    outputs = out / "outputs"
    assert sorted(p.name for p in outputs.iterdir()) == sorted(OUTPUT_FILES)
    record = json.loads((outputs / "gpu_recipe.json").read_text())
    assert record["precision"] == "bf16" and record["device"]["type"] == "cpu"
    assert record["teacher_steps"] == steps_for(record["training_budget_s"] * 2 / 3, record["step_s"]["edm"], 2)
    assert record["distill_steps"] == steps_for(record["training_budget_s"] / 3, record["step_s"]["cd"], 2)
    has_cuda = "CUDAExecutionProvider" in ort.get_available_providers()
    assert record["cuda_execution_provider"]["cuda_available"] == has_cuda
    cd = read_metadata(outputs / "default_cd.onnx")
    assert cd.kind == "consistency" and cd.raw["steps"] == record["distill_steps"]
    assert cd.raw["training"]["precision"] == "bf16"
    card = (outputs / "MODEL_CARD.md").read_text()
    assert "EDM (Heun 40)" in card and "no GPU" in card and "bf16 autocast" in card
    assert "its teacher (Heun 40)" in (outputs / "gpu_recipe.log").read_text()
    evaluation = json.loads((outputs / "evaluation.json").read_text())
    assert evaluation["spot_check"]["teacher_steps"] == 40
