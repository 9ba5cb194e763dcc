"""The radar's ego-velocity from the Doppler of its OS-CFAR detections."""

from __future__ import annotations

import numpy as np
import pytest

from radar_diffusion_ros.radar.cfar import OSCFARDetector
from radar_diffusion_ros.radar.config import RadarConfig
from radar_diffusion_ros.radar.ego_velocity import (
    EgoVelocityError,
    EgoVelocityParams,
    doppler_velocity_mps,
    estimate_ego_velocity,
)
from radar_diffusion_ros.radar.rah import RAHBuilder
from radar_diffusion_ros.sim.point_targets import point_scatterer_cube

CONFIG = RadarConfig.coloradar(with_coupling=False)
WAVEFORM = CONFIG.waveform


def test_doppler_bins_follow_the_waveform_resolution_and_unambiguous_velocity():
    velocities = doppler_velocity_mps(np.arange(128), 128, WAVEFORM.wavelength_m, WAVEFORM.chirp_loop_period_s)
    # The ColoRadar waveform (DESIGN: 3 tx, 128 loops, 130 us chirps from 77 GHz): lambda / (2 * 128 * 390 us).
    lambda_m = 299_792_458.0 / 78e9  # about the ramp's centre frequency
    assert (
        velocities[1] == pytest.approx(WAVEFORM.velocity_resolution_mps) == pytest.approx(lambda_m / 0.09984, rel=0.01)
    )
    assert velocities[64] == pytest.approx(-WAVEFORM.max_velocity_mps) == pytest.approx(-lambda_m / 1.56e-3, rel=0.01)
    assert velocities[0] == 0 and velocities[-1] < 0
    half_bins = doppler_velocity_mps(np.array([0.5, 127.5]), 128, WAVEFORM.wavelength_m, WAVEFORM.chirp_loop_period_s)
    assert half_bins == pytest.approx([0.5 * velocities[1], -0.5 * velocities[1]])  # between bins, and wrapped
    with pytest.raises(EgoVelocityError):
        doppler_velocity_mps(np.arange(128), 128, WAVEFORM.wavelength_m, 0.0)


def test_a_static_world_gives_the_radar_velocity_despite_outliers():
    rng = np.random.default_rng(0)
    velocity = np.array([0.9, -0.3])
    azimuth = rng.uniform(-1.0, 1.0, 120)  # within max_azimuth_deg (60)
    radial = -(velocity[0] * np.cos(azimuth) + velocity[1] * np.sin(azimuth)) + rng.normal(0, 0.01, 120)
    radial[:30] = rng.uniform(-2.5, 2.5, 30)  # a quarter moving targets, multipath and aliases
    estimate = estimate_ego_velocity(azimuth, radial)
    assert np.allclose(estimate.velocity_mps, velocity, atol=0.01)
    assert estimate.detections == 120 and 88 <= estimate.inliers <= 100
    assert np.allclose(estimate.covariance, estimate.covariance.T) and np.all(
        np.linalg.eigvalsh(estimate.covariance) > 0
    )
    # The floor keeps the covariance honest for the model errors a fit's residuals cannot show.
    assert np.all(np.sqrt(np.diag(estimate.covariance)) >= EgoVelocityParams().velocity_floor_mps)


def test_no_estimate_from_too_few_alike_or_inconsistent_detections():
    rng = np.random.default_rng(1)
    assert estimate_ego_velocity(np.zeros(3), np.zeros(3)) is None  # too few
    assert estimate_ego_velocity(np.full(40, 0.3), rng.normal(0, 0.01, 40)) is None  # one direction only
    assert estimate_ego_velocity(rng.uniform(-1, 1, 60), rng.uniform(-2.5, 2.5, 60)) is None  # nothing static
    with pytest.raises(EgoVelocityError, match="azimuths"):
        estimate_ego_velocity(np.zeros(10), np.zeros(9))
    with pytest.raises(EgoVelocityError):
        EgoVelocityParams(min_inlier_fraction=0.0)
    with pytest.raises(EgoVelocityError):
        EgoVelocityParams(inlier_threshold_mps=float("nan"))


@pytest.fixture(scope="module")
def detector():
    return OSCFARDetector(RAHBuilder(CONFIG))


def test_detections_carry_their_radial_velocity_between_doppler_bins(detector):
    """A receding target lands at positive range rate, refined to a fraction of a Doppler bin."""
    rng = np.random.default_rng(2)
    ranges, azimuths, radial = [3.0, 6.0, 9.0], np.deg2rad([-30.0, 5.0, 40.0]), [0.61, -0.95, 0.013]
    cube = point_scatterer_cube(CONFIG, ranges, azimuths, 400.0, radial, noise_std=2.0, rng=rng)
    detections = detector.detections(cube)
    velocities = detections.radial_velocity_mps(WAVEFORM.wavelength_m, WAVEFORM.chirp_loop_period_s)
    assert len(detections) == len(velocities) == len(detections.doppler_peak)
    for range_m, azimuth, rate in zip(ranges, azimuths, radial):
        near = (np.abs(detections.range_m - range_m) < 0.3) & detections.doppler_peak
        strongest = near & (detections.snr_db >= detections.snr_db[near].max() - 1e-9)
        assert np.allclose(velocities[strongest], rate, atol=0.25 * WAVEFORM.velocity_resolution_mps)
        assert np.min(np.abs(detections.azimuth_rad[strongest] - azimuth)) < np.deg2rad(4.0)
    assert np.array_equal(detections.points(), detector.detect(cube))


def test_ego_velocity_of_a_simulated_static_scene(detector):
    rng = np.random.default_rng(3)
    velocity = np.array([1.1, 0.4])  # the radar's, in its frame
    azimuth = np.deg2rad(np.linspace(-60, 60, 25))
    ranges = rng.uniform(2.0, 12.0, azimuth.size)
    radial = -(velocity[0] * np.cos(azimuth) + velocity[1] * np.sin(azimuth))
    cube = point_scatterer_cube(CONFIG, ranges, azimuth, 300.0, radial, noise_std=2.0, rng=rng)
    for detections in (detector.detections(cube), detector.velocity_detections(cube)):  # OS-CFAR's, the cheap ones
        estimate = detector.ego_velocity(detections)
        assert np.allclose(estimate.velocity_mps, velocity, atol=0.03)


def test_doppler_sidelobes_of_a_strong_target_are_not_used_as_range_rates(detector):
    """No window on slow time: a strong near target's Doppler sidelobes pass the CFAR at its range."""
    rng = np.random.default_rng(4)
    cube = point_scatterer_cube(
        CONFIG, [2.0, 7.0], np.deg2rad([10.0, -35.0]), [4000.0, 300.0], [-0.8, 0.4], noise_std=2.0, rng=rng
    )
    detections = detector.detections(cube)
    rates = detections.radial_velocity_mps(WAVEFORM.wavelength_m, WAVEFORM.chirp_loop_period_s)
    near = np.abs(detections.range_m - 2.0) < 0.3
    assert np.sum(near & detections.doppler_peak) > 1  # sidelobe peaks detected
    used = detections.velocity_mask()
    assert np.allclose(rates[used & near], -0.8, atol=0.01)
    far = np.abs(detections.range_m - 7.0) < 0.3
    assert np.any(used & far) and np.allclose(rates[used & far], 0.4, atol=0.01)
    assert np.sum(used & near) < 0.2 * np.sum(near)
    assert np.all(np.abs(np.rad2deg(detections.refined_azimuth_rad[used & near]) - 10.0) < 1.5)


def test_frames_without_a_scene_give_no_ego_velocity(detector):
    silent = np.zeros(WAVEFORM.cube_shape, dtype=np.complex64)
    noise = point_scatterer_cube(CONFIG, [5.0], [0.0], 0.0, noise_std=5.0, rng=np.random.default_rng(6))
    for cube in (silent, noise):
        for detections in (detector.detections(cube), detector.velocity_detections(cube)):
            assert detector.ego_velocity(detections) is None
    assert len(detector.detections(silent).velocity_mask()) == 0


def test_without_a_doppler_fft_the_ego_velocity_is_refused_clearly():
    from radar_diffusion_ros.radar.cfar import CFARParamsError
    from radar_diffusion_ros.radar.rah import RAHParams

    detector = OSCFARDetector(RAHBuilder(CONFIG, params=RAHParams(tdm_compensation=False)))
    cube = point_scatterer_cube(CONFIG, [5.0], [0.0], 300.0, [0.5], noise_std=2.0, rng=np.random.default_rng(7))
    with pytest.raises(CFARParamsError, match="tdm_compensation"):
        detector.ego_velocity(detector.velocity_detections(cube))


def test_pipeline_shares_the_rah_snapshots_with_os_cfar_and_the_ego_velocity(tmp_path):
    """The node's OS-CFAR cloud and ego-velocity come from the RAH's snapshots, not a second front end."""
    from node_helpers import export_tiny_model

    from radar_diffusion_ros.model.runner import load_runner
    from radar_diffusion_ros.pipeline import RadarPipeline

    pipeline = RadarPipeline(load_runner(export_tiny_model(tmp_path / "tiny.onnx")), CONFIG)
    rng = np.random.default_rng(4)
    velocity = np.array([0.8, -0.3])
    azimuth = np.deg2rad(np.linspace(-55, 55, 21))
    radial = -(velocity[0] * np.cos(azimuth) + velocity[1] * np.sin(azimuth))
    cube = point_scatterer_cube(
        CONFIG, rng.uniform(2.0, 12.0, azimuth.size), azimuth, 300.0, radial, noise_std=2.0, rng=rng
    )
    output = pipeline.process_cube(cube, stamp_s=1.0)
    assert output.snapshots is not None
    np.testing.assert_array_equal(output.rah, pipeline.builder(cube))
    np.testing.assert_array_equal(pipeline.cfar_points(output), pipeline.cfar.detect(cube))
    estimate = pipeline.ego_velocity(output)
    alone = pipeline.cfar.ego_velocity(pipeline.cfar.velocity_detections(cube))
    np.testing.assert_array_equal(estimate.velocity_mps, alone.velocity_mps)
    assert np.allclose(estimate.velocity_mps, velocity, atol=0.03)
    with pytest.raises(ValueError, match="cube or its snapshots"):
        pipeline.cfar.detect(None)


def test_moving_objects_in_a_static_scene_do_not_pull_the_ego_velocity(detector):
    """People or vehicles crossing the scene (a third of the returns, stronger than the walls) are outliers."""
    rng = np.random.default_rng(8)
    velocity = np.array([0.9, -0.2])
    static_azimuth = np.deg2rad(np.linspace(-58, 58, 24))
    static_radial = -(velocity[0] * np.cos(static_azimuth) + velocity[1] * np.sin(static_azimuth))
    mover_azimuth = np.deg2rad([-40.0, -12.0, 3.0, 22.0, 35.0, 50.0])
    mover_radial = static_radial.mean() + rng.choice([-1.0, 1.0], 6) * rng.uniform(0.6, 1.5, 6)
    cube = point_scatterer_cube(
        CONFIG,
        np.concatenate([rng.uniform(3.0, 12.0, 24), rng.uniform(2.5, 8.0, 6)]),
        np.concatenate([static_azimuth, mover_azimuth]),
        np.concatenate([np.full(24, 300.0), np.full(6, 900.0)]),
        np.concatenate([static_radial, mover_radial]),
        noise_std=2.0,
        rng=rng,
    )
    for detections in (detector.detections(cube), detector.velocity_detections(cube)):
        estimate = detector.ego_velocity(detections)
        assert np.allclose(estimate.velocity_mps, velocity, atol=0.05)
        assert estimate.inliers < 0.95 * estimate.detections  # the movers were found and left out
