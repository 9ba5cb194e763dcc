"""OS-CFAR baseline on analytic point targets."""

from dataclasses import replace

import numpy as np
import pytest

from radar_diffusion_ros.radar.cfar import CFARParamsError, OSCFARDetector, OSCFARParams
from radar_diffusion_ros.radar.config import RadarConfig
from radar_diffusion_ros.radar.rah import RAHBuilder
from radar_diffusion_ros.sim.point_targets import point_scatterer_cube

CONFIG = RadarConfig.coloradar(with_coupling=False)


@pytest.fixture(scope="module")
def detector():
    return OSCFARDetector(RAHBuilder(CONFIG))


def test_detects_point_targets_where_they_are(detector):
    rng = np.random.default_rng(5)
    targets = [(4.0, np.deg2rad(-30.0)), (9.0, np.deg2rad(25.0))]
    cube = point_scatterer_cube(
        CONFIG, [r for r, _ in targets], [a for _, a in targets], 400.0, [0.5, -0.8], noise_std=2.0, rng=rng
    )
    points = detector.detect(cube)
    assert points.shape[1] == 4 and points.dtype == np.float32 and np.all(points[:, 2] == 0)
    assert 2 <= len(points) < 200  # sparse
    for range_m, azimuth in targets:
        truth = np.array([range_m * np.cos(azimuth), range_m * np.sin(azimuth)])
        assert np.min(np.linalg.norm(points[:, :2] - truth, axis=1)) < 0.6
    # Every detection belongs to one of the targets (angular smearing, no clutter).
    distances = np.min(
        [np.hypot(points[:, 0] - r * np.cos(a), points[:, 1] - r * np.sin(a)) for r, a in targets], axis=0
    )
    assert np.all(distances < 0.3 * 9.0)


def test_noise_only_gives_few_false_alarms(detector):
    cube = point_scatterer_cube(CONFIG, [5.0], [0.0], 0.0, noise_std=5.0, rng=np.random.default_rng(1))
    assert len(detector.detect(cube)) < 10


def test_detect_many_matches_detect_and_thresholds_are_monotonic(detector):
    cube = point_scatterer_cube(
        CONFIG, [3.0, 6.0, 11.0], [0.3, -0.6, 0.1], [300.0, 100.0, 60.0], noise_std=3.0, rng=np.random.default_rng(2)
    )
    candidates = [replace(detector.params, rd_threshold_scale=s) for s in (4.0, 8.0, 16.0)]
    many = detector.detect_many(cube, candidates)
    np.testing.assert_array_equal(many[1], detector.detect(cube))
    assert len(many[0]) >= len(many[1]) >= len(many[2])
    with pytest.raises(CFARParamsError):
        detector.detect_many(cube, [replace(detector.params, angle_fft_size=64)])


def test_parameter_validation():
    with pytest.raises(CFARParamsError):
        OSCFARParams(rd_training_cells=1, rd_guard_cells=2)
    with pytest.raises(CFARParamsError):
        OSCFARParams(az_training_cells=5)
    with pytest.raises(CFARParamsError):
        OSCFARParams(rd_threshold_scale=0)
