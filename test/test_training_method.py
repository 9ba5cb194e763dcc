"""The reference's method settings as options: per-step clamp of the denoised estimate, dropout."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from model_helpers import make_dataset
from torch import nn

from radar_diffusion_ros.model import sampling
from radar_diffusion_ros.model.consistency import consistency_distillation_loss, heun_teacher_step
from radar_diffusion_ros.model.edm import DiffusionConfig
from radar_diffusion_ros.model.training import TrainConfig, TrainingError, load_checkpoint, make_trainer, train


class _Constant(nn.Module):
    """A "denoiser" that always answers ``value`` (out of the data range when |value| > 1)."""

    def __init__(self, value: float):
        super().__init__()
        self.value = value
        self.config = DiffusionConfig()

    def forward(self, x, sigma, rah=None):
        return torch.full_like(x, self.value) if torch.is_tensor(x) else np.full_like(x, self.value)


def test_heun_sampler_clamps_every_denoised_estimate_to_the_data_range():
    assert sampling.DENOISED_RANGE == (-1.0, 1.0)
    x = torch.randn(2, 1, 4, 4, generator=torch.Generator().manual_seed(0), dtype=torch.float64) * 80.0
    clamped = sampling.heun_sample(_Constant(3.0), x, 10)
    assert torch.allclose(clamped, sampling.heun_sample(_Constant(1.0), x, 10, denoised_range=None))
    assert not torch.allclose(clamped, sampling.heun_sample(_Constant(3.0), x, 10, denoised_range=None))
    as_numpy = sampling.heun_sample(lambda y, s: np.full_like(y, 3.0), x.numpy(), 10)  # the runner's path
    assert np.allclose(as_numpy, clamped.numpy())


def test_distillation_teacher_step_clamps_when_asked():
    x = torch.randn(2, 1, 4, 4, generator=torch.Generator().manual_seed(1))
    a, b = torch.tensor([2.0, 2.0]), torch.tensor([1.5, 1.5])
    clamped = heun_teacher_step(_Constant(-4.0), x, a, b, None, sampling.DENOISED_RANGE)
    assert torch.allclose(clamped, heun_teacher_step(_Constant(-1.0), x, a, b, None))
    assert not torch.allclose(clamped, heun_teacher_step(_Constant(-4.0), x, a, b, None))
    bev, rah = torch.full((2, 1, 4, 4), -1.0), torch.zeros(2, 1, 4, 4)
    student, target = _Constant(0.0), _Constant(0.5)  # the target answers the same whatever the teacher says
    losses = {
        clamp: float(
            consistency_distillation_loss(
                student, target, _Constant(-4.0), bev, rah, torch.Generator().manual_seed(2), 10, clamp_teacher=clamp
            )[0]
        )
        for clamp in (True, False)
    }
    assert losses[True] == losses[False] == pytest.approx(0.25)  # the clamp is in the teacher step only


def test_dropout_and_clamp_defaults_follow_the_reference_and_old_runs_keep_theirs():
    assert TrainConfig(mode="edm", dataset="d", out="o").dropout == 0.1
    assert TrainConfig(mode="cd", dataset="d", out="o", teacher="t").dropout == 0.0
    assert TrainConfig(mode="cd", dataset="d", out="o", teacher="t").clamp_teacher is True
    assert TrainConfig(mode="edm", dataset="d", out="o", dropout=0.3).dropout == 0.3
    with pytest.raises(TrainingError, match="dropout must be in"):
        TrainConfig(mode="edm", dataset="d", out="o", dropout=1.0)
    old = TrainConfig.from_dict({"mode": "cd", "dataset": "d", "out": "o", "teacher": "t"})
    assert (old.dropout, old.clamp_teacher, old.precision) == (0.0, False, "fp32")


def test_teacher_trains_with_dropout_the_student_without_and_the_teacher_samples_in_eval_mode(tmp_path):
    ds = make_dataset(tmp_path / "ds", shape=(16, 16), train_frames=(8,), test_frames=(4,), seed=5)
    common = dict(dataset=str(ds), steps=1, batch_size=4, lr=1e-3, preview=False, precision="fp32")
    train(TrainConfig(mode="edm", out=str(tmp_path / "t"), **common), progress=False)
    teacher = load_checkpoint(tmp_path / "t" / "checkpoint.pt")
    assert teacher["net_config"]["dropout"] == 0.1
    config = TrainConfig(mode="cd", out=str(tmp_path / "s"), teacher=str(tmp_path / "t" / "checkpoint.pt"), **common)
    trainer = make_trainer(config, progress=False)
    assert trainer.net_config.dropout == 0.0 and not trainer.teacher.training
    assert {m.p for m in trainer.teacher.modules() if isinstance(m, nn.Dropout)} == {0.1}
    assert {m.p for m in trainer.model.modules() if isinstance(m, nn.Dropout)} == {0.0}


def test_multistep_consistency_sampling_renoises_the_clamped_estimate():
    inputs = []

    def f(x, sigma):
        inputs.append(x)
        return torch.full_like(x, 5.0)

    x = torch.zeros(1, 1, 64, 64)
    out = sampling.consistency_sample(f, x, 2, lambda: torch.zeros(1, 1, 64, 64))
    assert float(inputs[1].mean()) == pytest.approx(1.0)  # clamp(5) re-noised with zero noise
    assert float(out.max()) == 1.0


def test_exported_models_record_the_clamp_and_runners_follow_it(tmp_path):
    from radar_diffusion_ros.grid import PolarGrid
    from radar_diffusion_ros.model.edm import EDMDenoiser
    from radar_diffusion_ros.model.export import build_metadata, export_model
    from radar_diffusion_ros.model.runner import EDMRunner, _denoised_range
    from radar_diffusion_ros.model.unet import UNet, preset_config

    grid = PolarGrid(num_range_bins=16, num_azimuth_bins=16)
    model = EDMDenoiser(UNet(preset_config("small", image_size=16))).eval()
    export_model(model, tmp_path / "edm.onnx", build_metadata(model, grid), check=False)
    runner = EDMRunner(tmp_path / "edm.onnx", expected_grid=grid)
    assert runner.metadata.raw["denoised_range"] == [-1.0, 1.0]
    assert _denoised_range(runner.metadata) == (-1.0, 1.0)
    runner.metadata.raw.pop("denoised_range")  # as in a model exported before the clamp existed
    assert _denoised_range(runner.metadata) is None
