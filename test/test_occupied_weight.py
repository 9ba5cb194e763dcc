"""The occupied-pixel loss weight: the teacher's denoising error and the student's distillation distance."""

from __future__ import annotations

import pytest
import torch

from radar_diffusion_ros.model.consistency import consistency_distillation_loss
from radar_diffusion_ros.model.edm import edm_loss
from radar_diffusion_ros.model.training import TrainConfig, TrainingError


class _ConstantDenoiser(torch.nn.Module):
    """Predicts free space everywhere (-1): its error is all on the occupied pixels."""

    def __init__(self):
        super().__init__()
        from radar_diffusion_ros.model.edm import DiffusionConfig

        self.config = DiffusionConfig()

    def forward(self, x, sigma, rah):
        return torch.full_like(x, -1.0)


def test_occupied_weight_scales_the_error_on_occupied_pixels():
    bev = torch.full((2, 1, 8, 8), -1.0)
    bev[0, 0, 2, 3] = bev[1, 0, 5, 5] = bev[1, 0, 5, 6] = 1.0
    rah = torch.zeros_like(bev)
    denoiser = _ConstantDenoiser()
    plain, _ = edm_loss(denoiser, bev, rah, torch.Generator().manual_seed(0))
    same, _ = edm_loss(denoiser, bev, rah, torch.Generator().manual_seed(0), occupied_weight=1.0)
    weighted, _ = edm_loss(denoiser, bev, rah, torch.Generator().manual_seed(0), occupied_weight=4.0)
    assert float(same) == pytest.approx(float(plain))
    assert float(weighted) == pytest.approx(4.0 * float(plain), rel=1e-6)
    with pytest.raises(TrainingError, match="occupied_weight"):
        TrainConfig(mode="edm", dataset="d", out="o", occupied_weight=0.0)
    with pytest.raises(TrainingError, match="l2"):
        TrainConfig(
            mode="cd", dataset="d", out="o", teacher="t.pt", occupied_weight=2.0, distance="lpips", lpips_weights="w"
        )


class _TargetBEV(_ConstantDenoiser):
    """A distillation target that answers the training BEV itself: the student's error is on its occupied pixels."""

    def __init__(self, bev):
        super().__init__()
        self.bev = bev

    def forward(self, x, sigma, rah):
        return self.bev


def test_distillation_occupied_weight_scales_the_l2_distance_on_occupied_pixels():
    bev = torch.full((2, 1, 8, 8), -1.0)
    bev[0, 0, 2, 3] = bev[1, 0, 5, 5] = 1.0
    rah = torch.zeros_like(bev)
    student, target, teacher = _ConstantDenoiser(), _TargetBEV(bev), _ConstantDenoiser()

    def loss(weight):
        value, _ = consistency_distillation_loss(
            student, target, teacher, bev, rah, torch.Generator().manual_seed(0), num_scales=8, occupied_weight=weight
        )
        return float(value)

    assert loss(1.0) == pytest.approx(4.0 * 2 / (2 * 64))  # (1 - -1)^2 on 2 of 2 x 64 pixels
    assert loss(3.0) == pytest.approx(3.0 * loss(1.0), rel=1e-6)
    config = TrainConfig(mode="cd", dataset="d", out="o", teacher="t.pt", occupied_weight=3.0)
    assert config.occupied_weight == 3.0
