"""BEV targets: extrinsics, FOV crop, floor and ceiling removal, rasterisation on the RAH grid."""

import math

import numpy as np
import pytest

from radar_diffusion_ros.data.bev import BEVBuilder, BEVError, BEVParams, estimate_plane_offset
from radar_diffusion_ros.geometry import SensorRig
from radar_diffusion_ros.grid import PolarGrid

GRID = PolarGrid()
RIG = SensorRig.coloradar()
SENSOR_HEIGHT = 1.3  # radar above the floor
CEILING = 2.9  # ceiling above the floor
WALL_X = 6.0  # a wall across the radar's view, x = 6 m in the radar frame, |y| <= 4 m


def os1_scan_of_a_room(wall_x=WALL_X, wall_half_width=4.0, ceiling=CEILING, noise_m=0.01, seed=0):
    """An OS1-64 scan (64 beams over +-16.6 deg, 1024 columns) computed here in closed form.

    Room in the radar frame: floor at z = -SENSOR_HEIGHT, ceiling at ceiling - SENSOR_HEIGHT, the
    wall x = wall_x for |y| <= wall_half_width, and far walls x = +-20, y = +-20 bounding the rest.
    Returns (points in the LiDAR frame (N, 4), the same points in the radar frame, labels).
    """
    rng = np.random.default_rng(seed)
    lidar_in_radar = RIG.lidar_to_radar
    origin = lidar_in_radar.translation
    elevations = np.radians(np.linspace(16.6, -16.6, 64))
    azimuths = 2 * np.pi * np.arange(1024) / 1024
    el, az = np.meshgrid(elevations, azimuths, indexing="ij")
    d_lidar = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1).reshape(-1, 3)
    d = d_lidar @ lidar_in_radar.rotation.T  # directions in the radar frame
    t = np.full(len(d), np.inf)
    label = np.full(len(d), "", dtype=object)
    floor_z, ceiling_z = -SENSOR_HEIGHT, ceiling - SENSOR_HEIGHT
    with np.errstate(divide="ignore", invalid="ignore"):
        candidates = {
            "floor": np.where(d[:, 2] < 0, (floor_z - origin[2]) / d[:, 2], np.inf),
            "ceiling": np.where(d[:, 2] > 0, (ceiling_z - origin[2]) / d[:, 2], np.inf),
            "wall": np.where(d[:, 0] > 0, (wall_x - origin[0]) / d[:, 0], np.inf),
            "far": np.minimum.reduce(
                [np.where(s * d[:, i] > 0, (s * 20 - origin[i]) / d[:, i], np.inf) for i in (0, 1) for s in (-1, 1)]
            ),
        }
    wall_y = origin[1] + candidates["wall"] * d[:, 1]
    candidates["wall"] = np.where(np.abs(wall_y) <= wall_half_width, candidates["wall"], np.inf)
    for name, value in candidates.items():
        better = value < t
        t[better], label[better] = value[better], name
    t = t + rng.normal(0, noise_m, t.size)
    radar_points = origin + d * t[:, None]
    lidar_points = np.column_stack([lidar_in_radar.inverse().apply(radar_points), np.full(len(t), 100.0)]).astype(
        np.float32
    )
    return lidar_points, radar_points, label


def test_a_wall_lands_on_its_pixels_with_floor_and_ceiling_removed():
    lidar_points, radar_points, label = os1_scan_of_a_room()
    builder = BEVBuilder(GRID, RIG.lidar_to_radar)
    bev, kept = builder(lidar_points)
    assert bev.shape == GRID.shape and bev.dtype == np.float32 and set(np.unique(bev)) <= {0.0, 1.0}
    assert builder.last_sensor_height_m == pytest.approx(SENSOR_HEIGHT, abs=0.1)
    assert builder.last_ceiling_height_m == pytest.approx(CEILING - SENSOR_HEIGHT, abs=0.1)
    # Expected: the wall returns inside the radar's field of view (elevation within +-20 deg) and the
    # band of obstacles (0.5 m above the floor to 1 m above the radar).
    wall = radar_points[label == "wall"]
    elevation = np.degrees(np.arctan2(wall[:, 2], np.hypot(wall[:, 0], wall[:, 1])))
    params = BEVParams()
    band = (wall[:, 2] >= params.min_height_above_floor_m - SENSOR_HEIGHT) & (wall[:, 2] <= params.max_height_m)
    wall = wall[(np.abs(elevation) <= 20) & band]
    expected = GRID.rasterize_xy(wall[:, 0], wall[:, 1])
    hit = (bev > 0) & (expected > 0)
    assert hit.sum() >= 0.95 * expected.sum()
    assert (bev > 0).sum() <= hit.sum() + 3  # nothing but the wall (a few pixels of slack)
    # Floor and ceiling pixels (they fill rings at 4-16 m) are gone: every kept point is on the wall.
    assert np.all(np.abs(kept[:, 0] - WALL_X) < 0.1)
    assert kept.dtype == np.float32 and kept.shape[1] == 3


def test_floor_and_ceiling_would_dominate_without_removal():
    lidar_points, _, _ = os1_scan_of_a_room()
    raw = BEVBuilder(GRID, RIG.lidar_to_radar, BEVParams(ground_removal="none", ceiling_removal="none"))(lidar_points)[
        0
    ]
    removed = BEVBuilder(GRID, RIG.lidar_to_radar)(lidar_points)[0]
    assert raw.sum() > 3 * removed.sum()


def test_the_extrinsic_moves_lidar_points_into_the_radar_frame():
    builder = BEVBuilder(GRID, RIG.lidar_to_radar, BEVParams(ground_removal="none", ceiling_removal="none"))
    radar_point = np.array([[7.3, -2.1, 0.4]])
    lidar_point = np.column_stack([RIG.lidar_to_radar.inverse().apply(radar_point), [1.0]])
    kept = builder.filter(lidar_point)
    assert np.allclose(kept, radar_point, atol=1e-5)
    # In the LiDAR's own coordinates the point is behind the radar: without the extrinsic it would vanish.
    assert lidar_point[0, 0] < 0
    image = builder.image(kept)
    rows, cols, _ = GRID.xy_to_pixels(radar_point[:, 0], radar_point[:, 1])
    assert image[rows[0], cols[0]] == 1.0 and image.sum() == 1.0


def test_points_outside_the_radar_fov_are_cropped():
    no_band = BEVParams(ground_removal="none", ceiling_removal="none", max_height_m=None)
    builder = BEVBuilder(GRID, RIG.lidar_to_radar, no_band)
    radar = np.array(
        [
            [5.0, 0.0, 0.0],  # kept
            [5.0, 0.0, 5.0 * math.tan(math.radians(19.0))],  # kept: 19 deg up
            [5.0, 0.0, 5.0 * math.tan(math.radians(21.0))],  # above 20 deg
            [-3.0, 1.0, 0.0],  # behind
            [16.5, 0.0, 0.0],  # beyond the grid
            [0.1, 0.0, 0.0],  # closer than min_range_m
            [np.nan, 1.0, 1.0],  # invalid
        ]
    )
    lidar = np.column_stack([RIG.lidar_to_radar.inverse().apply(np.nan_to_num(radar)), np.ones(len(radar))])
    lidar[-1, 0] = np.nan
    kept = builder.filter(lidar)
    assert np.allclose(kept, radar[:2], atol=1e-5)


def test_plane_heights_are_estimated_and_absent_ceilings_detected():
    lidar_points, radar_points, label = os1_scan_of_a_room()
    assert estimate_plane_offset(radar_points, upward=False, min_points=150) == pytest.approx(SENSOR_HEIGHT, abs=0.1)
    assert estimate_plane_offset(radar_points, upward=True, min_points=150) == pytest.approx(
        CEILING - SENSOR_HEIGHT, abs=0.1
    )
    assert estimate_plane_offset(radar_points[radar_points[:, 2] < 0], upward=True, min_points=150) is None
    # Open sky: whatever dense layer the estimate finds, no plane is removed from the walls.
    sky_lidar, sky_radar, sky_label = os1_scan_of_a_room(ceiling=np.inf)
    bev, kept = BEVBuilder(GRID, RIG.lidar_to_radar)(sky_lidar)
    wall = sky_radar[sky_label == "wall"]
    wall = wall[np.abs(np.degrees(np.arctan2(wall[:, 2], np.hypot(wall[:, 0], wall[:, 1])))) <= 20]
    params = BEVParams()
    above_floor = wall[
        wall[:, 2] > -SENSOR_HEIGHT + max(params.ground_clearance_m, params.min_height_above_floor_m) + 0.03
    ]
    above_floor = above_floor[above_floor[:, 2] <= params.max_height_m]
    assert np.all(np.abs(kept[:, 0] - WALL_X) < 0.1) and len(kept) >= 0.995 * len(above_floor)


def test_bev_params_are_validated_and_recorded():
    with pytest.raises(BEVError, match="ground_removal"):
        BEVParams(ground_removal="ransac")
    with pytest.raises(BEVError, match="Patchwork"):
        BEVBuilder(GRID, RIG.lidar_to_radar, BEVParams(patchwork={"no_such_parameter": 1}))(os1_scan_of_a_room()[0])
    description = BEVBuilder(GRID, RIG.lidar_to_radar).describe()
    assert description["elevation_limit_deg"] == 20.0 and description["ground_removal"] == "patchworkpp"
    assert BEVParams.from_dict(BEVParams().to_dict()) == BEVParams()
    with pytest.raises(BEVError, match=r"\(N, >=3\)"):
        BEVBuilder(GRID).filter(np.zeros((3, 2)))


def test_the_obstacle_band_drops_lawn_and_canopy_and_keeps_a_pole():
    """Outdoors: grass tops 0.3 m above the floor and a canopy 2.5 m up are not obstacles; a pole is.

    Points are given in the radar frame (identity extrinsic) with the floor known; the paper's
    target (``BEVParams.paper()``) keeps all three.
    """
    rng = np.random.default_rng(3)
    floor = SENSOR_HEIGHT
    grass = np.column_stack([rng.uniform(3, 5, 400), rng.uniform(-1, 1, 400), np.full(400, 0.3 - floor)])
    canopy = np.column_stack([rng.uniform(8, 10, 400), rng.uniform(2, 4, 400), np.full(400, 2.5 - floor)])
    pole = np.column_stack([np.full(60, 6.0), np.full(60, -3.0), np.linspace(0.0, 2.5, 60) - floor])
    cloud = np.vstack([grass, canopy, pole]).astype(np.float32)
    known_floor = dict(ground_removal="none", ceiling_removal="none", sensor_height_m=floor)
    kept = BEVBuilder(GRID, None, BEVParams(**known_floor)).filter(cloud)
    assert len(kept) and np.all(np.abs(kept[:, :2] - [6.0, -3.0]) < 1e-5)
    assert kept[:, 2].min() >= 0.5 - floor and kept[:, 2].max() <= 1.0
    paper = BEVBuilder(GRID, None, BEVParams.paper().__class__(**{**BEVParams.paper().to_dict(), **known_floor}))
    assert len(paper.filter(cloud)) == len(cloud)
    # A record from before the band existed means the paper's target.
    old_record = {k: v for k, v in BEVParams.paper().to_dict().items() if k != "min_height_above_floor_m"}
    assert BEVParams.from_dict(old_record) == BEVParams.paper()
    with pytest.raises(BEVError, match="min_height_above_floor_m"):
        BEVParams(min_height_above_floor_m=-1.0)


def test_target_points_are_the_centres_of_the_occupied_cells():
    """The ground truth every comparison uses: cell (i, j) of a BEV target at (range_i, azimuth_j), z dropped."""
    bev = np.zeros(GRID.shape, np.uint8)
    bev[40, 64] = 1
    bev[10, 0] = 1
    points = GRID.target_points(bev)
    assert points.shape == (2, 2)
    for i, j in ((10, 0), (40, 64)):
        r, a = GRID.range_centers_m()[i], GRID.azimuth_centers_rad()[j]
        assert np.any(np.all(np.isclose(points, [r * math.cos(a), r * math.sin(a)], atol=1e-5), axis=1))
    assert GRID.target_points(np.zeros(GRID.shape)).shape == (0, 2)
