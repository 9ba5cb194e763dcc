"""Training of the small preset on a tiny generated dataset: loss, resume, LPIPS path, DDP, CLI."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from model_helpers import make_dataset

from radar_diffusion_ros.cli import main as cli_main
from radar_diffusion_ros.data.dataset import torch_dataset
from radar_diffusion_ros.model.consistency import consistency_distillation_loss
from radar_diffusion_ros.model.edm import EDMDenoiser, bev_to_model, edm_loss, rah_to_model
from radar_diffusion_ros.model.lpips import LPIPS
from radar_diffusion_ros.model.runner import read_metadata
from radar_diffusion_ros.model.training import (
    TrainConfig,
    TrainingError,
    build_model,
    load_checkpoint,
    make_trainer,
    read_log,
    train,
)
from radar_diffusion_ros.model.unet import UNet, preset_config

REPO = Path(__file__).resolve().parents[1]
SHAPE = (16, 16)
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("model_training")
    make_dataset(root / "ds", shape=SHAPE, train_frames=(24, 24), test_frames=(8,), seed=3)
    return root


@pytest.fixture(scope="module")
def teacher(workdir) -> Path:
    """An EDM teacher trained for 300 steps (shared by the tests below)."""
    config = TrainConfig(
        mode="edm",
        dataset=str(workdir / "ds"),
        out=str(workdir / "teacher"),
        steps=300,
        batch_size=8,
        lr=2e-3,
        log_every=10,
        checkpoint_every=100,
    )
    train(config, progress=False)
    return workdir / "teacher" / "checkpoint.pt"


def _fixed_batch(workdir):
    data = torch_dataset(workdir / "ds", "train", 1)
    rah = torch.stack([data[i]["rah"] for i in range(len(data))])
    bev = torch.stack([data[i]["bev"] for i in range(len(data))])
    return rah_to_model(rah), bev_to_model(bev)


def _mean_edm_loss(denoiser, rah, bev, repeats=8) -> float:
    g = torch.Generator().manual_seed(123)
    with torch.no_grad():
        return sum(float(edm_loss(denoiser, bev, rah, g)[0]) for _ in range(repeats)) / repeats


def test_edm_training_lowers_the_loss(workdir, teacher):
    rah, bev = _fixed_batch(workdir)
    untrained = EDMDenoiser(UNet(preset_config("small", image_size=SHAPE[0]))).eval()
    trained = build_model(load_checkpoint(teacher), "ema")
    before, after = _mean_edm_loss(untrained, rah, bev), _mean_edm_loss(trained, rah, bev)
    comments, rows = read_log(workdir / "teacher" / "log.csv")
    first, last = float(rows[0]["loss"]), sum(float(r["loss"]) for r in rows[-5:]) / 5
    print(
        f"\nEDM loss on a fixed batch: {before:.3f} untrained -> {after:.3f} after 300 steps; log {first:.3f} -> {last:.3f}"
    )
    assert after < 0.6 * before
    assert last < 0.7 * first
    assert comments == ["# loss: edm_weighted_mse (no --lpips-weights given)"]
    assert [int(r["step"]) for r in rows] == list(range(10, 301, 10))
    for name in ("loss.png", "preview.png", "run.json"):
        assert (workdir / "teacher" / name).stat().st_size > 0
    checkpoint = load_checkpoint(teacher)
    assert checkpoint["step"] == 300 and checkpoint["kind"] == "edm"
    assert checkpoint["loss_used"].startswith("edm_weighted_mse")
    assert set(checkpoint) >= {"model", "ema", "optimizer", "rng", "data_order", "dataset"}
    assert checkpoint["dataset"]["frames"] == 48 and len(checkpoint["dataset"]["sha256"]) == 64


@pytest.fixture(scope="module")
def student(workdir, teacher) -> Path:
    """The teacher distilled for 60 steps."""
    config = TrainConfig(
        mode="cd",
        dataset=str(workdir / "ds"),
        out=str(workdir / "student"),
        teacher=str(teacher),
        steps=60,
        batch_size=8,
        lr=2e-4,
        log_every=10,
    )
    train(config, progress=False)
    return workdir / "student" / "checkpoint.pt"


def test_distillation_reduces_the_consistency_loss(workdir, teacher, student):
    checkpoint = load_checkpoint(student)
    assert checkpoint["kind"] == "consistency" and "target" in checkpoint
    assert checkpoint["loss_used"] == "cd_l2 (mean squared error)"
    assert checkpoint["teacher"]["step"] == 300
    teacher_model = build_model(load_checkpoint(teacher), "ema")
    student = build_model(checkpoint, "model")
    target = build_model({**checkpoint, "ema": checkpoint["target"]}, "ema")
    # The student starts as a copy of the teacher; distillation must lower its consistency loss.
    initial = build_model({**checkpoint, "model": load_checkpoint(teacher)["ema"]}, "model")
    rah, bev = _fixed_batch(workdir)

    def distance(model, tgt):
        g = torch.Generator().manual_seed(5)
        with torch.no_grad():
            return (
                sum(float(consistency_distillation_loss(model, tgt, teacher_model, bev, rah, g)[0]) for _ in range(8))
                / 8
            )

    before, after = distance(initial, initial), distance(student, target)
    print(f"\nconsistency loss on a fixed batch: {before:.2e} at the teacher's weights -> {after:.2e} after 60 steps")
    assert after < before


def _same_state(a: dict, b: dict) -> bool:
    if a.keys() != b.keys():
        return False
    for key in a:
        x, y = a[key], b[key]
        if isinstance(x, dict):
            if not _same_state(x, y):
                return False
        elif torch.is_tensor(x):
            if not torch.equal(x, y):
                return False
        elif x != y:
            return False
    return True


@pytest.mark.parametrize("mode", ["edm", "cd"])
def test_resume_matches_an_uninterrupted_run(workdir, teacher, mode):
    common = dict(mode=mode, dataset=str(workdir / "ds"), batch_size=8, lr=1e-3, log_every=1, preview=False)
    if mode == "cd":
        common["teacher"] = str(teacher)
    # 6 batches per epoch: the interrupted run resumes at step 4 and crosses an epoch boundary.
    train(TrainConfig(out=str(workdir / f"{mode}_straight"), steps=8, **common), progress=False)
    train(TrainConfig(out=str(workdir / f"{mode}_resumed"), steps=4, **common), progress=False)
    trainer = make_trainer(TrainConfig(out=str(workdir / f"{mode}_resumed"), steps=8, **common), progress=False)
    assert trainer.resumed and trainer.step == 4
    trainer.run()
    a = load_checkpoint(workdir / f"{mode}_straight" / "checkpoint.pt")
    b = load_checkpoint(workdir / f"{mode}_resumed" / "checkpoint.pt")
    for key in ["model", "ema", "optimizer"] + (["target"] if mode == "cd" else []):
        assert _same_state(a[key], b[key]), key
    assert a["step"] == b["step"] == 8 and a["data_order"] == b["data_order"]
    rows_a = read_log(workdir / f"{mode}_straight" / "log.csv")[1]
    rows_b = read_log(workdir / f"{mode}_resumed" / "log.csv")[1]
    assert [r["step"] for r in rows_a] == [r["step"] for r in rows_b]
    assert [r["loss"] for r in rows_a] == [r["loss"] for r in rows_b]


def test_resume_refuses_changed_settings(workdir, teacher):
    out = workdir / "changed"
    train(
        TrainConfig(
            mode="edm", dataset=str(workdir / "ds"), out=str(out), steps=2, batch_size=8, lr=1e-3, preview=False
        ),
        progress=False,
    )
    with pytest.raises(TrainingError, match="batch_size"):
        make_trainer(
            TrainConfig(mode="edm", dataset=str(workdir / "ds"), out=str(out), steps=4, batch_size=4, lr=1e-3),
            progress=False,
        )
    restarted = make_trainer(
        TrainConfig(
            mode="edm", dataset=str(workdir / "ds"), out=str(out), steps=4, batch_size=4, lr=1e-3, restart=True
        ),
        progress=False,
    )
    assert restarted.step == 0 and not restarted.resumed


def test_training_errors_are_clear(workdir, teacher, student):
    with pytest.raises(TrainingError, match="dataset.json"):
        make_trainer(TrainConfig(mode="edm", dataset=str(workdir / "nowhere"), out=str(workdir / "x")), progress=False)
    with pytest.raises(TrainingError, match="fewer than the batch size"):
        make_trainer(
            TrainConfig(mode="edm", dataset=str(workdir / "ds"), out=str(workdir / "x"), batch_size=64), progress=False
        )
    with pytest.raises(TrainingError, match="teacher"):
        TrainConfig(mode="cd", dataset=str(workdir / "ds"), out=str(workdir / "x"))
    with pytest.raises(TrainingError, match="EDM"):
        make_trainer(
            TrainConfig(mode="cd", dataset=str(workdir / "ds"), out=str(workdir / "x"), teacher=str(student)),
            progress=False,
        )
    with pytest.raises(TrainingError, match="RAH frames"):
        make_trainer(
            TrainConfig(
                mode="cd", dataset=str(workdir / "ds"), out=str(workdir / "x"), teacher=str(teacher), history_frames=2
            ),
            progress=False,
        )


def test_lpips_loss_is_used_and_recorded(workdir, teacher, tmp_path):
    weights = tmp_path / "lpips_random_alex.pth"
    torch.manual_seed(0)
    lpips = LPIPS("alex")  # random backbone: only the code path is under test
    with torch.no_grad():
        for name, p in lpips.named_parameters():
            if name.startswith("lin"):
                p.uniform_(0.0, 1.0)  # LPIPS's linear weights are non-negative
    torch.save(lpips.state_dict(), weights)
    out = workdir / "edm_lpips"
    train(
        TrainConfig(
            mode="edm",
            dataset=str(workdir / "ds"),
            out=str(out),
            steps=3,
            batch_size=8,
            lr=1e-3,
            log_every=1,
            lpips_weights=str(weights),
            preview=False,
        ),
        progress=False,
    )
    checkpoint = load_checkpoint(out / "checkpoint.pt")
    assert checkpoint["loss_used"].startswith(
        "0.8*edm_weighted_mse + 0.2*lpips[lpips-alex lpips_random_alex.pth sha256:"
    )
    comments, rows = read_log(out / "log.csv")
    assert comments == [f"# loss: {checkpoint['loss_used']}"]
    assert {"mse", "lpips"} <= set(rows[0]) and float(rows[0]["lpips"]) > 0
    cd_out = workdir / "cd_lpips"
    train(
        TrainConfig(
            mode="cd",
            dataset=str(workdir / "ds"),
            out=str(cd_out),
            teacher=str(teacher),
            steps=2,
            batch_size=8,
            lr=1e-4,
            lpips_weights=str(weights),
            distance="lpips",
            preview=False,
        ),
        progress=False,
    )
    assert load_checkpoint(cd_out / "checkpoint.pt")["loss_used"].startswith("cd_lpips[lpips-alex")
    with pytest.raises(TrainingError, match="not found"):
        make_trainer(
            TrainConfig(
                mode="edm",
                dataset=str(workdir / "ds"),
                out=str(workdir / "y"),
                lpips_weights=str(tmp_path / "missing.pth"),
            ),
            progress=False,
        )


def test_cli_train_distill_export(workdir, teacher, tmp_path, capsys):
    ds = str(workdir / "ds")
    assert (
        cli_main(
            [
                "train",
                "--dataset",
                ds,
                "--out",
                str(tmp_path / "t"),
                "--steps",
                "3",
                "--batch-size",
                "8",
                "--lr",
                "1e-3",
                "--no-progress",
                "--no-preview",
            ]
        )
        == 0
    )
    assert (
        cli_main(
            [
                "distill",
                "--teacher",
                str(tmp_path / "t" / "checkpoint.pt"),
                "--dataset",
                ds,
                "--out",
                str(tmp_path / "s"),
                "--steps",
                "2",
                "--batch-size",
                "8",
                "--no-progress",
                "--no-preview",
            ]
        )
        == 0
    )
    assert (
        cli_main(["export", "--checkpoint", str(tmp_path / "s" / "checkpoint.pt"), "--out", str(tmp_path / "cd.onnx")])
        == 0
    )
    out = capsys.readouterr().out
    assert "consistency model, small preset" in out and (tmp_path / "cd.onnx").stat().st_size > 0
    assert (
        cli_main(["train", "--dataset", str(tmp_path / "nothing"), "--out", str(tmp_path / "u"), "--steps", "1"]) == 2
    )
    assert "dataset.json" in capsys.readouterr().err


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_process_gloo_ddp_matches_a_single_process(workdir, tmp_path):
    """torchrun with 2 CPU processes on 127.0.0.1 takes the same optimiser steps as one process."""
    args = [
        "train",
        "--dataset",
        str(workdir / "ds"),
        "--steps",
        "2",
        "--batch-size",
        "8",
        "--lr",
        "1e-2",
        "--threads",
        "1",
        "--device",
        "cpu",
        "--precision",
        "fp32",
        "--dropout",
        "0",
        "--no-progress",
        "--no-preview",
        "--no-flip",
    ]
    env = dict(
        os.environ,
        PYTHONPATH=f"{REPO}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
        GLOO_SOCKET_IFNAME="lo",
        OMP_NUM_THREADS="1",
    )
    command = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--nnodes",
        "1",
        "--nproc-per-node",
        "2",
        "--master-addr",
        "127.0.0.1",
        "--master-port",
        str(_free_port()),
        "-m",
        "radar_diffusion_ros.cli",
        *args,
        "--out",
        str(tmp_path / "ddp"),
    ]
    result = subprocess.run(command, env=env, capture_output=True, text=True, timeout=180)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "global batch 8 on 2 process(es)" in result.stdout
    single = subprocess.run(
        [sys.executable, "-m", "radar_diffusion_ros.cli", *args, "--out", str(tmp_path / "single")],
        env=env,
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert single.returncode == 0, single.stderr[-3000:]
    ddp, one = (
        load_checkpoint(tmp_path / "ddp" / "checkpoint.pt"),
        load_checkpoint(tmp_path / "single" / "checkpoint.pt"),
    )
    assert ddp["data_order"]["world_size"] == 2 and one["data_order"]["world_size"] == 1
    torch.manual_seed(0)
    initial = UNet(preset_config("small", image_size=SHAPE[0])).state_dict()
    moved = worst = 0.0
    for key, w0 in initial.items():
        step_ddp, step_one = ddp["model"][key] - w0, one["model"][key] - w0
        moved = max(moved, float(step_one.abs().max()))
        worst = max(worst, float((step_ddp - step_one).abs().max()))
    print(f"\nlargest weight change {moved:.3e}; largest DDP vs single-process difference {worst:.3e}")
    assert moved > 1e-3  # the steps did move the weights (with RAdam's first steps, by lr * gradient)
    assert worst < 1e-4 * moved


def test_train_default_runs_all_phases_and_resumes(workdir, tmp_path, capsys):
    out = tmp_path / "default"
    args = [
        "train-default",
        "--dataset",
        str(workdir / "ds"),
        "--out",
        str(out),
        "--teacher-steps",
        "20",
        "--distill-steps",
        "6",
        "--batch-size",
        "8",
        "--checkpoint-every",
        "10",
        "--distill-occupied-weight",
        "2",
        "--no-progress",
    ]
    assert cli_main(args) == 0
    printed = capsys.readouterr().out
    assert "estimated time on this machine" in printed and "install with: cp" in printed
    summary = json.loads((out / "recipe.json").read_text())
    assert summary["teacher"]["step"] == 20 and summary["student"]["step"] == 6
    # The distillation's occupied-pixel weight reaches the student only.
    assert load_checkpoint(out / "student" / "checkpoint.pt")["train_config"]["occupied_weight"] == 2.0
    assert load_checkpoint(out / "teacher" / "checkpoint.pt")["train_config"]["occupied_weight"] == 1.0
    cd, edm = read_metadata(out / "default_cd.onnx"), read_metadata(out / "default_edm.onnx")
    assert cd.kind == "consistency" and edm.kind == "edm" and cd.preset == edm.preset == "small"
    assert cd.threshold == summary["threshold_tuning"]["consistency"]["threshold"]
    # The whole candidate table is kept, and the pick follows the rule: F within tolerance, then Chamfer.
    tuning = summary["threshold_tuning"]["consistency"]
    assert "Chamfer" in tuning["rule"] and any(
        row["threshold"] == cd.threshold and row["qualifies"] for row in tuning["table"]
    )
    # The peak threshold is tuned after it (0: off) and exported with it, for each model.
    assert cd.peak_threshold == tuning["peak_threshold"] == summary["models"]["consistency"]["peak_threshold"]
    assert edm.peak_threshold == summary["threshold_tuning"]["edm"]["peak_threshold"]
    # The teacher's threshold is tuned on up to 96 training frames (here all 48 of the split).
    assert summary["recipe"]["teacher_threshold_frames"] == 96 and summary["threshold_tuning"]["edm"]["frames"] == 48
    assert any(row["threshold"] == 0.0 for row in tuning["peak_table"])
    # The mean of 4 samples gets its own threshold, tuned on training frames too.
    assert cd.threshold_for(4) == summary["threshold_tuning"]["consistency_mean_of_4"]["threshold"]
    # The exported metadata names the dataset and checkpoint, not folders of the training machine.
    assert cd.raw["training"]["dataset"] == "ds" and cd.raw["training"]["checkpoint"] == "checkpoint.pt"
    assert cd.raw["teacher"]["path"] == "checkpoint.pt"
    assert cd.raw["teacher"]["step"] == 20 and cd.raw["steps"] == 6 and cd.raw["training"]["frames"] == 48
    # Running it again finds both phases complete and only re-exports.
    assert cli_main(args) == 0
    printed = capsys.readouterr().out
    assert "teacher 0 of 20 steps left" in printed and "up to date" in printed
