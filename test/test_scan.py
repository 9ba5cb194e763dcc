"""The BEV as a 2-D laser scan (radar/scan): a simulated corridor against its walls' analytic ranges, an empty scene."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radar_diffusion_ros.grid import GridError, PolarGrid
from radar_diffusion_ros.scan import Scan, scan_from_bev
from radar_diffusion_ros.sim.raycast import SceneGeometry, cast

GRID = PolarGrid()
LEFT_WALL_M, RIGHT_WALL_M = 1.2, 1.6  # y of the corridor's walls: +1.2 m (left), -1.6 m (right); open ahead


def scan_points(scan: Scan) -> np.ndarray:
    """``(N, 2)`` x, y of the beams that have a return."""
    angles = scan.angle_min_rad + np.arange(scan.ranges_m.size) * scan.angle_increment_rad
    hit = np.isfinite(scan.ranges_m)
    r = scan.ranges_m[hit].astype(np.float64)
    return np.stack([r * np.cos(angles[hit]), r * np.sin(angles[hit])], axis=1)


def corridor_bev(seed: int = 3) -> np.ndarray:
    """A 'probability' image of a straight corridor seen by a planar LiDAR at the radar's origin:
    ray-cast wall hits rasterized on the grid at 0.7-0.95, with sub-threshold clutter nearer."""
    geometry = SceneGeometry(
        segments=[[-5.0, LEFT_WALL_M, 60.0, LEFT_WALL_M], [-5.0, -RIGHT_WALL_M, 60.0, -RIGHT_WALL_M]],
        segment_z=[[-1.0, 2.0], [-1.0, 2.0]],
        segment_material=[0, 0],
        slab_polygons=[],
        slab_z=np.zeros((0, 2)),
        slab_material=np.zeros(0),
        floor_z=-1.0,
        ceiling_z=None,
        floor_material=0,
        ceiling_material=0,
    )
    rng = np.random.default_rng(seed)
    headings = np.linspace(-math.pi / 2, math.pi / 2, 16385)
    hits = cast(geometry, np.zeros(3), headings, np.zeros(1), 40.0, np.zeros(1), rng)
    with np.errstate(invalid="ignore"):  # inf * 0 for rays that hit nothing
        points = hits.points()[0]
    points = points[np.isfinite(points[:, 0])]
    occupied = GRID.rasterize_xy(points[:, 0], points[:, 1]) > 0
    probability = np.where(occupied, rng.uniform(0.7, 0.95, GRID.shape), 0.0).astype(np.float32)
    clutter = rng.random(GRID.shape) < 0.05
    probability[clutter & ~occupied] = 0.3  # below the threshold: never a return
    return probability


def nearest_wall_m(low_rad: float, high_rad: float) -> float:
    """Smallest distance to a wall over the azimuths [low, high] (each wall's range is monotonic there)."""
    ranges = [math.inf]
    for angle in (low_rad, high_rad):
        if angle > 0:
            ranges.append(LEFT_WALL_M / math.sin(angle))
        elif angle < 0:
            ranges.append(RIGHT_WALL_M / -math.sin(angle))
    return min(ranges)


def test_corridor_scan_matches_the_analytic_ranges_of_its_walls():
    threshold = 0.5
    probability = corridor_bev()
    scan = scan_from_bev(GRID, probability, threshold, scan_time_s=0.1)
    dr, da = GRID.range_resolution_m, GRID.azimuth_resolution_rad
    assert scan.ranges_m.shape == scan.intensities.shape == (GRID.num_azimuth_bins,)
    assert scan.ranges_m.dtype == np.float32
    checked = inf_checked = 0
    for j, centre in enumerate(GRID.azimuth_centers_rad()):
        expected = nearest_wall_m(centre - da / 2, centre + da / 2)
        if abs(expected - GRID.max_range_m) < 2 * dr:
            continue  # a column that reaches the grid's end partly
        if expected > GRID.max_range_m:
            assert scan.ranges_m[j] == np.inf and scan.intensities[j] == 0.0, (j, scan.ranges_m[j])
            inf_checked += 1
            continue
        expected_row_centre = (math.floor(expected / dr) + 0.5) * dr
        assert abs(scan.ranges_m[j] - expected_row_centre) <= dr + 1e-6, (
            j,
            math.degrees(centre),
            scan.ranges_m[j],
            expected,
        )
        row = int(round(scan.ranges_m[j] / dr - 0.5))
        assert scan.intensities[j] == pytest.approx(probability[row, j])
        assert 0.7 <= scan.intensities[j] <= 0.95
        checked += 1
    # The open corridor ahead: beams between the walls' 16 m points see nothing (REP-117: inf).
    assert checked > 100 and inf_checked >= 5, (checked, inf_checked)
    exact = np.mean(
        [
            abs(scan.ranges_m[j] - (math.floor(nearest_wall_m(c - da / 2, c + da / 2) / dr) + 0.5) * dr) < 1e-5
            for j, c in enumerate(GRID.azimuth_centers_rad())
            if nearest_wall_m(c - da / 2, c + da / 2) < GRID.max_range_m - 2 * dr
        ]
    )
    assert exact > 0.9, exact
    # Walls are where the scan says: left beams at y = +1.2 m, right beams at y = -1.6 m.
    xy = scan_points(scan)
    left, right = xy[xy[:, 1] > 0], xy[xy[:, 1] < 0]
    assert np.median(left[:, 1]) == pytest.approx(LEFT_WALL_M, abs=dr)
    assert np.median(right[:, 1]) == pytest.approx(-RIGHT_WALL_M, abs=dr)


def test_scan_geometry_follows_the_grid_and_rep_103_117():
    scan = scan_from_bev(GRID, corridor_bev(), 0.5, scan_time_s=0.1)
    centres = GRID.azimuth_centers_rad()
    assert scan.angle_min_rad == pytest.approx(centres[0]) and scan.angle_max_rad == pytest.approx(centres[-1])
    assert scan.angle_min_rad < 0 < scan.angle_max_rad  # counter-clockwise: right (-y) first
    assert scan.angle_increment_rad == pytest.approx(GRID.azimuth_resolution_rad)
    beams = round((scan.angle_max_rad - scan.angle_min_rad) / scan.angle_increment_rad) + 1
    assert beams == scan.ranges_m.size == GRID.num_azimuth_bins
    assert scan.range_min_m == pytest.approx(GRID.range_resolution_m / 2)
    assert scan.range_max_m == pytest.approx(GRID.max_range_m)
    assert (scan.time_increment_s, scan.scan_time_s) == (0.0, pytest.approx(0.1))
    finite = scan.ranges_m[np.isfinite(scan.ranges_m)]
    assert np.all((finite >= scan.range_min_m) & (finite <= scan.range_max_m))


def test_max_range_shortens_the_scan_like_the_cloud():
    probability = corridor_bev()
    full = scan_from_bev(GRID, probability, 0.5)
    short = scan_from_bev(GRID, probability, 0.5, max_range_m=5.0)
    assert short.range_max_m == 5.0
    near = np.isfinite(full.ranges_m) & (full.ranges_m <= 5.0)
    np.testing.assert_array_equal(short.ranges_m[near], full.ranges_m[near])
    assert np.all(np.isinf(short.ranges_m[~near])) and np.all(short.intensities[~near] == 0)
    # The same cells the pipeline turns into points: the nearest point per column is the scan's range.
    points = GRID.image_to_points(np.where(GRID.range_centers_m()[:, None] <= 5.0, probability, 0), 0.5)
    columns = np.floor((np.arctan2(points[:, 1], points[:, 0]) - GRID.azimuth_min_rad) / GRID.azimuth_resolution_rad)
    for j in np.unique(columns.astype(int)):
        nearest = np.hypot(points[columns == j, 0], points[columns == j, 1]).min()
        assert short.ranges_m[j] == pytest.approx(nearest, abs=1e-5)


def test_empty_scene_gives_no_returns():
    scan = scan_from_bev(GRID, np.zeros(GRID.shape, np.float32), 0.5)
    assert np.all(np.isinf(scan.ranges_m)) and np.all(scan.ranges_m > 0)
    assert np.all(scan.intensities == 0)
    assert scan_points(scan).shape == (0, 2)
    # Below the threshold everywhere is empty too.
    assert np.all(np.isinf(scan_from_bev(GRID, np.full(GRID.shape, 0.49, np.float32), 0.5).ranges_m))


def test_a_wrong_image_shape_is_refused():
    with pytest.raises(GridError, match="does not match the grid"):
        scan_from_bev(GRID, np.zeros((64, 128)), 0.5)
    with pytest.raises(GridError, match="occupancy mask shape"):
        scan_from_bev(GRID, np.zeros(GRID.shape), 0.5, occupied=np.zeros((64, 128), bool))


def test_a_given_occupancy_mask_is_used_as_is():
    """The pipeline hands the cloud's mask to the scan: the same beams as computing it again."""
    from radar_diffusion_ros.occupancy import occupied_cells

    probability = corridor_bev()
    mask = occupied_cells(probability, 0.5, 0.25)
    given = scan_from_bev(GRID, probability, 0.5, 8.0, peak_threshold=0.25, occupied=mask)
    again = scan_from_bev(GRID, probability, 0.5, 8.0, peak_threshold=0.25)
    np.testing.assert_array_equal(given.ranges_m, again.ranges_m)
    np.testing.assert_array_equal(given.intensities, again.intensities)
    only_first_column = np.zeros(GRID.shape, bool)
    only_first_column[10, 0] = True
    one = scan_from_bev(GRID, probability, 0.5, occupied=only_first_column)
    assert np.isfinite(one.ranges_m).sum() == 1 and one.ranges_m[0] == pytest.approx(GRID.range_centers_m()[10])
