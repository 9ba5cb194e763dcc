"""U-Net presets, EDM and consistency identities, samplers and LPIPS (no training, no files beyond tmp)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from radar_diffusion_ros.model import sampling
from radar_diffusion_ros.model.consistency import ConsistencyFunction, heun_teacher_step
from radar_diffusion_ros.model.edm import DiffusionConfig, EDMDenoiser, bev_to_model, model_to_bev, rah_to_model
from radar_diffusion_ros.model.lpips import LPIPS, LPIPSError, load_lpips
from radar_diffusion_ros.model.unet import PRESETS, UNet, UNetConfigError, count_parameters, preset_config

SD = 0.5


def _randomised(net: torch.nn.Module, seed: int = 0) -> torch.nn.Module:
    """Random weights everywhere, including the zero-initialised output layers, so F(x) != 0."""
    torch.manual_seed(seed)
    with torch.no_grad():
        for p in net.parameters():
            p.normal_(0.0, 0.05)
    return net.eval()


class GaussianDenoiser(torch.nn.Module):
    """Exact denoiser for data ~ N(mu, s^2) per pixel: D(x, sigma) = (s^2 x + sigma^2 mu) / (s^2 + sigma^2)."""

    def __init__(self, mu: float, s: float):
        super().__init__()
        self.mu, self.s = mu, s

    def forward(self, x, sigma, rah=None):
        sigma = torch.as_tensor(sigma, dtype=x.dtype).reshape(-1, 1, 1, 1) if torch.is_tensor(sigma) else sigma
        return (self.s**2 * x + sigma**2 * self.mu) / (self.s**2 + sigma**2)


def test_paper_preset_has_34m_parameters_and_small_is_small():
    paper = UNet(preset_config("paper"))
    small = UNet(preset_config("small"))
    n_paper, n_small = count_parameters(paper), count_parameters(small)
    print(
        f"\nparameters: paper preset {n_paper:,} ({n_paper / 1e6:.2f} M), small preset {n_small:,} ({n_small / 1e6:.2f} M)"
    )
    assert abs(n_paper - 34e6) / 34e6 < 0.05
    assert n_small * 4 < 30e6  # float32 ONNX file well under 30 MB
    cfg = PRESETS["paper"]
    assert (cfg.model_channels, cfg.channel_mult, cfg.num_res_blocks) == (64, (1, 1, 2, 3, 4), 3)
    assert cfg.attention_resolutions == (32, 16, 8) and cfg.use_scale_shift_norm and cfg.image_size == 128


def test_unet_history_channels_and_shapes():
    net = UNet(preset_config("small", history_frames=3, image_size=32))
    assert net.config.in_channels == 4
    out = net(torch.zeros(2, 4, 32, 32), torch.zeros(2))
    assert out.shape == (2, 1, 32, 32)
    with pytest.raises(UNetConfigError):
        preset_config("small", image_size=24)  # 24 / 2 cannot be halved three times
    with pytest.raises(UNetConfigError):
        preset_config("nonexistent")


def test_normalisation_maps_unit_interval_to_model_range():
    x = torch.tensor([0.0, 0.25, 1.0])
    assert torch.allclose(bev_to_model(x), torch.tensor([-1.0, -0.5, 1.0]))
    assert torch.allclose(rah_to_model(x), torch.tensor([-1.0, -0.5, 1.0]))
    assert torch.allclose(model_to_bev(torch.tensor([-3.0, 0.0, 1.0, 2.0])), torch.tensor([0.0, 0.5, 1.0, 1.0]))


def test_edm_preconditioning_identities():
    denoiser = EDMDenoiser(UNet(preset_config("small", image_size=16)))
    sigma = torch.tensor([0.002, 0.1, 0.5, 2.0, 80.0], dtype=torch.float64)
    c_skip, c_out, c_in, c_noise = denoiser.preconditioning(sigma)
    assert torch.allclose(c_skip, SD**2 / (sigma**2 + SD**2))
    assert torch.allclose(c_out, sigma * SD / torch.sqrt(sigma**2 + SD**2))
    assert torch.allclose(c_in, 1 / torch.sqrt(sigma**2 + SD**2))
    assert torch.allclose(c_noise, torch.log(sigma) / 4)
    # EDM's loss weight lambda = (sigma^2 + sd^2) / (sigma sd)^2 is 1 / c_out^2.
    weight = (sigma**2 + SD**2) / (sigma * SD) ** 2
    assert torch.allclose(weight * c_out**2, torch.ones_like(sigma))
    # Unit variance of the network input and of its effective training target for data of std sd.
    g = torch.Generator().manual_seed(0)
    y = torch.randn(200_000, generator=g, dtype=torch.float64) * SD
    n = torch.randn(200_000, generator=g, dtype=torch.float64)
    for s in (0.05, 1.0, 20.0):
        cs, co, ci, _ = denoiser.preconditioning(torch.tensor(s, dtype=torch.float64))
        x = y + s * n
        assert abs(float((ci * x).std()) - 1.0) < 0.01
        assert abs(float(((y - cs * x) / co).std()) - 1.0) < 0.01
    # With the untrained network (zero output layer) D(x, sigma) = c_skip x.
    x = torch.randn(2, 1, 16, 16)
    s = torch.tensor([0.3, 7.0])
    assert torch.allclose(denoiser(x, s, torch.zeros(2, 1, 16, 16)), (SD**2 / (s**2 + SD**2)).reshape(-1, 1, 1, 1) * x)


def test_consistency_boundary_condition_is_exact():
    model = ConsistencyFunction(_randomised(UNet(preset_config("small", image_size=16))))
    x = torch.randn(3, 1, 16, 16) * 0.7
    rah = torch.rand(3, 1, 16, 16) * 2 - 1
    with torch.no_grad():
        at_min = model(x, torch.full((3,), 0.002), rah)
        above = model(x, torch.full((3,), 0.01), rah)
    assert torch.equal(at_min, x)
    assert not torch.allclose(above, x, atol=1e-4)  # the network does contribute above sigma_min
    sigma = torch.tensor([0.002, 0.5, 80.0], dtype=torch.float64)
    c_skip, c_out, _, _ = model.preconditioning(sigma)
    assert torch.allclose(c_skip, SD**2 / ((sigma - 0.002) ** 2 + SD**2))
    assert torch.allclose(c_out, (sigma - 0.002) * SD / torch.sqrt(sigma**2 + SD**2))
    assert c_skip[0] == 1.0 and c_out[0] == 0.0


def test_karras_grid_end_points_and_shape():
    sigmas = sampling.karras_sigmas(40)
    assert sigmas[0] == 80.0 and sigmas[-1] == 0.002 and len(sigmas) == 40
    assert np.all(np.diff(sigmas) < 0)
    i = 13
    expected = (80 ** (1 / 7) + i / 39 * (0.002 ** (1 / 7) - 80 ** (1 / 7))) ** 7
    assert math.isclose(sigmas[i], expected, rel_tol=1e-12)
    grid = sampling.consistency_discretisation(40)
    assert grid[0] == 0.002 and grid[-1] == 80.0 and np.all(np.diff(grid) > 0)
    steps = sampling.multistep_sigmas(3)
    assert steps[0] == 80.0 and len(steps) == 3 and np.all(steps > 0.002) and np.all(np.diff(steps) < 0)
    with pytest.raises(ValueError):
        sampling.consistency_discretisation(1)


def test_heun_sampler_solves_the_probability_flow_ode():
    """For Gaussian data the ODE solution is mu + (x_T - mu) s / sqrt(s^2 + sigma_max^2); Heun is second order."""
    mu, s = 0.3, 0.4
    x_t = torch.randn(4, 1, 8, 8, generator=torch.Generator().manual_seed(1), dtype=torch.float64) * 80.0
    exact = mu + (x_t - mu) * s / math.sqrt(s**2 + 80.0**2)
    errors = {}
    for num_steps in (18, 40, 80):
        calls = []

        def denoise(x, sigma, calls=calls):
            calls.append(sigma)
            return GaussianDenoiser(mu, s)(x, sigma)

        out = sampling.heun_sample(denoise, x_t, num_steps, denoised_range=None)  # Gaussian data: unbounded
        assert len(calls) == 2 * num_steps - 1
        assert calls[0] == 80.0 and calls[-1] == pytest.approx(0.002)
        errors[num_steps] = float((out - exact).abs().max())
    assert errors[80] < 5e-3 and errors[18] > errors[40] > errors[80]
    assert errors[40] / errors[80] > 3.0  # halving the step size cuts the error ~4x


def test_heun_teacher_step_follows_the_ode():
    mu, s = -0.2, 0.5
    teacher = GaussianDenoiser(mu, s)
    grid = sampling.consistency_discretisation(40)
    x = torch.randn(2, 1, 4, 4, dtype=torch.float64) * grid[30]
    a, b = torch.tensor([grid[30]] * 2, dtype=torch.float64), torch.tensor([grid[29]] * 2, dtype=torch.float64)
    stepped = heun_teacher_step(teacher, x, a, b, None)
    exact = mu + (x - mu) * math.sqrt(s**2 + grid[29] ** 2) / math.sqrt(s**2 + grid[30] ** 2)
    assert float((stepped - exact).abs().max()) < 1e-3 * float(exact.abs().max())


def test_consistency_sampling_renoises_on_the_karras_grid():
    seen = []

    def f(x, sigma):
        seen.append((sigma, float(x.std())))
        return torch.zeros_like(x)

    x = torch.randn(64, 1, 16, 16, generator=torch.Generator().manual_seed(0)) * 80.0
    sampling.consistency_sample(f, x, 4, lambda: torch.randn(64, 1, 16, 16))
    sigmas = [s for s, _ in seen]
    assert sigmas == [float(v) for v in sampling.multistep_sigmas(4)]
    for sigma, std in seen:  # each input is f's output (zeros) plus noise of std sqrt(sigma^2 - sigma_min^2)
        assert std == pytest.approx(math.sqrt(sigma**2 - 0.002**2), rel=0.05)


def test_diffusion_config_defaults_match_the_paper():
    cfg = DiffusionConfig()
    assert (cfg.sigma_min, cfg.sigma_max, cfg.sigma_data, cfg.rho, cfg.p_mean, cfg.p_std) == (
        0.002,
        80.0,
        0.5,
        7.0,
        -1.2,
        1.2,
    )
    assert sampling.DEFAULT_THRESHOLD == pytest.approx(64 / 255)


@pytest.mark.parametrize("net", ["alex", "vgg"])
def test_lpips_from_a_local_file(tmp_path, net):
    torch.manual_seed(0)
    reference = LPIPS(net)
    with torch.no_grad():
        for name, p in reference.named_parameters():
            if name.startswith("lin"):
                p.uniform_(0.0, 1.0)  # LPIPS's linear weights are non-negative
    path = tmp_path / f"lpips_{net}.pth"
    torch.save(reference.state_dict(), path)
    loaded = load_lpips(path)
    assert loaded.net_name == net and "sha256:" in loaded.source
    a = torch.rand(2, 1, 64, 64) * 2 - 1
    b = (a + 0.3 * torch.randn_like(a)).clamp(-1, 1)
    assert torch.allclose(loaded(a, a), torch.zeros(2), atol=1e-6)
    d = loaded(a, b)
    assert d.shape == (2,) and bool((d > 0).all())
    assert torch.allclose(d, reference(a, b))
    assert not any(p.requires_grad for p in loaded.parameters())


def test_lpips_bad_files_name_the_problem(tmp_path):
    with pytest.raises(LPIPSError, match="not found"):
        load_lpips(tmp_path / "missing.pth")
    corrupt = tmp_path / "corrupt.pth"
    corrupt.write_bytes(b"not a torch file")
    with pytest.raises(LPIPSError, match="corrupt.pth"):
        load_lpips(corrupt)
    partial = tmp_path / "backbone_only.pth"
    torch.save({k: v for k, v in LPIPS("alex").state_dict().items() if not k.startswith("lin")}, partial)
    with pytest.raises(LPIPSError, match="lack"):
        load_lpips(partial)
