"""Synthetic FMCW radar and LiDAR: signal convention, RAH placement, coupling, noise, occlusion, scenes."""

import math

import numpy as np
import pytest

from radar_diffusion_ros.geometry import RigidTransform
from radar_diffusion_ros.grid import PolarGrid
from radar_diffusion_ros.radar.adc import samples_to_cube
from radar_diffusion_ros.radar.config import RadarConfig
from radar_diffusion_ros.radar.rah import RAHBuilder, RAHParams
from radar_diffusion_ros.sim import raycast
from radar_diffusion_ros.sim.lidar import LidarSimParams, LidarSimulator
from radar_diffusion_ros.sim.radar import RadarSimParams, RadarSimulator
from radar_diffusion_ros.sim.scenes import SCENE_KINDS, SceneBuilder, Trajectory, make_scene, material_array
from radar_diffusion_ros.sim.sequence import SequenceParams, SequenceSimulator
from radar_diffusion_ros.sim.signal import Scatterers, coupling_time_signal, synthesize_cube

C = 299_792_458.0
CONFIG = RadarConfig.coloradar(with_coupling=False)
GRID = PolarGrid()


def direction(azimuth_deg, elevation_deg=0.0):
    a, e = np.deg2rad(azimuth_deg), np.deg2rad(elevation_deg)
    return np.array([[math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)]])


def exact_cube(range_m, velocity_mps, departure, arrival, amplitude=100.0, axis_sign=-1.0):
    """The convention written out element by element: phase 2 pi (f0 + S t_s) tau, with
    tau = 2 (R + v (t_c + t_s)) / c - (p_tx . u_dep + p_rx . u_arr) / c, t_c = (c N_tx + t) T_chirp."""
    wf, ant = CONFIG.waveform, CONFIG.antenna
    num_tx, num_rx, num_chirps, num_samples = wf.cube_shape
    t_s = wf.adc_start_time_s + np.arange(num_samples) / wf.adc_sample_frequency_hz
    # The ColoRadar rig (the dataset tools' convention): antenna_cfg's azimuth axis along -y and its
    # elevation axis along -z of the radar frame (TI's upright board rolled 180 deg); +1 for upright.
    unit = axis_sign * C / ant.design_frequency_hz / 2
    tx_y, tx_z = ant.tx_positions[:, 0] * unit, ant.tx_positions[:, 1] * unit
    rx_y, rx_z = ant.rx_positions[:, 0] * unit, ant.rx_positions[:, 1] * unit
    advance = (tx_y * departure[0, 1] + tx_z * departure[0, 2])[:, None] + (
        rx_y * arrival[0, 1] + rx_z * arrival[0, 2]
    )[None, :]
    chirp_start = (np.arange(num_chirps)[None, :] * num_tx + np.arange(num_tx)[:, None]) * wf.chirp_period_s
    r = range_m + velocity_mps * (chirp_start[:, None, :, None] + t_s)
    tau = 2 * r / C - advance[:, :, None, None] / C
    return amplitude * np.exp(2j * np.pi * (wf.start_frequency_hz + wf.frequency_slope_hz_per_s * t_s) * tau)


def one(range_m, velocity, departure, arrival=None, amplitude=100.0):
    arrival = departure if arrival is None else arrival
    return Scatterers(np.array([amplitude]), np.array([range_m]), np.array([velocity]), departure, arrival.copy())


@pytest.mark.parametrize("velocity", [0.0, 1.3, -2.0])
def test_synthesis_follows_the_phase_convention(velocity):
    u = direction(23.0, 7.0)
    reference = exact_cube(6.3, velocity, u, u)
    exact = synthesize_cube(CONFIG, one(6.3, velocity, u), range_migration_blocks=CONFIG.waveform.num_chirps_per_frame)
    assert np.max(np.abs(exact - reference)) < 0.05  # 100-count scatterer, float32 phases
    # Default: range migration within a frame evaluated per half frame; the phase error it leaves is
    # the residual migration S (n / fs) 2 v dt / c, under one radian here.
    blocks = synthesize_cube(CONFIG, one(6.3, velocity, u), range_migration_blocks=2)
    wf = CONFIG.waveform
    dt = wf.frame_duration_s / 4
    bound = 2 * np.pi * wf.frequency_slope_hz_per_s * wf.sampling_time_s * 2 * abs(velocity) * dt / C
    phase_error = np.abs(np.angle(blocks * np.conj(reference)))
    assert phase_error.max() <= bound + 0.01


def test_synthesis_of_the_upright_mounting_mirrors_the_array():
    u = direction(23.0, 7.0)
    upright = CONFIG.with_orientation("ti_upright")
    blocks = upright.waveform.num_chirps_per_frame
    reference = exact_cube(6.3, 0.4, u, u, axis_sign=1.0)
    assert np.max(np.abs(synthesize_cube(upright, one(6.3, 0.4, u), range_migration_blocks=blocks) - reference)) < 0.05
    assert np.max(np.abs(synthesize_cube(CONFIG, one(6.3, 0.4, u), range_migration_blocks=blocks) - reference)) > 50


def test_bistatic_paths_use_departure_for_tx_and_arrival_for_rx():
    dep, arr = direction(-30.0), direction(20.0, -5.0)
    reference = exact_cube(4.0, 0.7, dep, arr)
    cube = synthesize_cube(CONFIG, one(4.0, 0.7, dep, arr), range_migration_blocks=CONFIG.waveform.num_chirps_per_frame)
    assert np.max(np.abs(cube - reference)) < 0.05
    swapped = synthesize_cube(
        CONFIG, one(4.0, 0.7, arr, dep), range_migration_blocks=CONFIG.waveform.num_chirps_per_frame
    )
    assert np.max(np.abs(swapped - reference)) > 50


@pytest.fixture(scope="module")
def builder():
    return RAHBuilder(CONFIG, GRID)


@pytest.mark.parametrize(
    "range_m,azimuth_deg,velocity", [(2.4, -55.0, 0.0), (5.2, 0.0, 1.2), (8.7, 31.0, -0.8), (12.9, -12.0, 2.0)]
)
def test_simulated_point_scatterer_lands_on_its_rah_pixel(builder, range_m, azimuth_deg, velocity):
    cube = synthesize_cube(CONFIG, one(range_m, velocity, direction(azimuth_deg)))
    rah = builder(cube)
    row, col = np.unravel_index(np.argmax(rah), rah.shape)
    rows, cols, inside = GRID.polar_to_pixels(range_m, np.deg2rad(azimuth_deg))
    assert inside
    assert abs(row - int(rows)) <= 1 and abs(col - int(cols)) <= 1


def test_elevated_scatterer_appears_at_the_azimuth_of_its_3d_direction(builder):
    # A planar array measures the direction cosine cos(el) sin(az): the RAH peak is at asin of it.
    cube = synthesize_cube(CONFIG, one(6.0, 0.0, direction(40.0, 35.0)))
    col = np.unravel_index(np.argmax(builder(cube)), GRID.shape)[1]
    apparent = math.degrees(math.asin(math.cos(math.radians(35)) * math.sin(math.radians(40))))
    expected = int(GRID.polar_to_pixels(6.0, math.radians(apparent))[1])
    assert abs(col - expected) <= 1
    assert abs(col - int(GRID.polar_to_pixels(6.0, math.radians(40.0))[1])) >= 4


def test_coupling_leakage_is_cancelled_by_the_rah_builders_removal():
    config = RadarConfig.coloradar()
    signal = coupling_time_signal(config)
    cube = np.broadcast_to(signal[:, :, None, :], config.waveform.cube_shape).astype(np.complex64)
    uncropped = RAHParams(crop_low_fraction=0.0, crop_high_fraction=0.0)
    leakage = RAHBuilder(RadarConfig.coloradar(with_coupling=False), GRID, uncropped).range_profiles(cube)
    signature = config.coupling.signature
    bins = signature.shape[-1]
    # Without removal the windowed range FFT of every chirp is the calibration's signature.
    # Entry k of coupling_calib.txt is range FFT bin k + 1 (ARPG drops the DC bin first).
    assert np.allclose(leakage[..., 1 : bins + 1], signature[:, :, None, :], atol=0.5)
    residual = RAHBuilder(config, GRID, uncropped).range_profiles(cube)
    assert np.abs(residual[..., 1 : bins + 1]).max() < 0.5
    # Beyond the calibrated bins nothing leaks until the cropped last 5 % (negative beat frequencies).
    assert np.abs(residual[..., bins + 1 : 122]).max() < 0.5
    # Quantised to int16 as in a real frame, the default builder sees only rounding noise.
    quantised = (np.round(cube.real) + 1j * np.round(cube.imag)).astype(np.complex64)
    assert np.abs(RAHBuilder(config, GRID).range_profiles(quantised)).max() < 20.0
    assert np.abs(RAHBuilder(RadarConfig.coloradar(with_coupling=False), GRID).range_profiles(quantised)).max() > 100.0


def test_frame_is_int16_with_clipping_and_the_configured_noise():
    sim = RadarSimulator(RadarConfig.coloradar(), RadarSimParams(noise_std=9.0, coupling=False))
    rng = np.random.default_rng(0)
    noise = sim.samples(Scatterers.empty(), rng)
    assert noise.dtype == np.int16 and noise.size == CONFIG.waveform.num_samples_int16
    assert np.std(noise.astype(np.float64)) == pytest.approx(9.0, rel=0.02)
    loud = sim.samples(one(3.0, 0.0, direction(0.0), amplitude=1e6), rng)
    assert loud.max() == 32767 and loud.min() == -32768
    assert np.mean(np.abs(loud.astype(np.int32)) == 32767) + np.mean(loud == -32768) > 0.5


def room_builder(size=(10.0, 8.0), height=3.0):
    builder = SceneBuilder("test", np.random.default_rng(0), height, "floor")
    w, d = size
    builder.wall(
        np.array([[-w / 2, -d / 2], [w / 2, -d / 2], [w / 2, d / 2], [-w / 2, d / 2]]),
        0.0,
        height,
        "concrete",
        mirror=True,
        closed=True,
    )
    return builder


def test_ray_caster_hits_walls_floor_ceiling_and_slab_tops():
    builder = room_builder()
    builder.box((2.0, 0.0), (1.0, 1.0), 0.7, 0.75, "wood")
    scene = builder.build(np.zeros((2, 2)), False)
    porosity = material_array("lidar_porosity")
    rng = np.random.default_rng(0)
    origin = np.array([0.0, 0.0, 1.5])
    hits = raycast.cast(scene.geometry, origin, np.array([np.pi / 2, np.pi]), np.tan([0.0]), 40.0, porosity, rng)
    assert hits.t[0] == pytest.approx([4.0, 5.0])
    assert np.all(hits.kind == raycast.SEGMENT)
    down = raycast.cast(scene.geometry, origin, np.array([np.pi]), np.tan([-np.pi / 8]), 40.0, porosity, rng)
    assert down.kind[0, 0] == raycast.FLOOR and down.t[0, 0] == pytest.approx(1.5 / math.tan(np.pi / 8))
    up = raycast.cast(scene.geometry, origin, np.array([np.pi]), np.tan([np.pi / 6]), 40.0, porosity, rng)
    assert up.kind[0, 0] == raycast.CEILING and up.t[0, 0] == pytest.approx(1.5 / math.tan(np.pi / 6))
    # Straight at the table: the ray passes over its side faces and lands on its top.
    tan_el = -(1.5 - 0.75) / 2.0
    table = raycast.cast(scene.geometry, origin, np.array([0.0]), np.array([tan_el]), 40.0, porosity, rng)
    assert table.kind[0, 0] == raycast.SLAB_TOP and table.t[0, 0] == pytest.approx(2.0)
    assert table.normals(scene.geometry)[0, 0].tolist() == [0.0, 0.0, 1.0]


def test_occluded_features_are_not_radar_scatterers():
    builder = room_builder((12.0, 12.0))
    builder.wall(np.array([[3.0, -2.0], [3.0, 2.0]]), 0.0, 3.0, "concrete")
    builder.feature((5.0, 0.0), 0.0, 3.0, 100.0)  # behind the inner wall
    builder.feature((2.0, 3.0), 0.0, 3.0, 100.0)  # in view
    scene = builder.build(np.zeros((2, 2)), False)
    sim = RadarSimulator(RadarConfig.coloradar(), RadarSimParams(multipath=False))
    pose = RigidTransform.from_yaw(0.0, (0.0, 0.0, 1.2))
    scat = sim.scatterers(scene, pose, np.zeros(3), np.random.default_rng(1))
    # The features (100 m^2) outshine every wall patch; only the visible one is there.
    strong = scat.range_m[scat.amplitude > 0.3 * scat.amplitude.max()]
    assert strong.size >= 1
    assert np.all(np.abs(strong - math.hypot(2.0, 3.0)) < 0.01)


def test_backscatter_is_strong_near_normal_incidence_and_weak_at_grazing():
    builder = SceneBuilder("test", np.random.default_rng(0), None, "lawn")
    builder.wall(np.array([[4.0, -30.0], [4.0, 30.0]]), 0.0, 5.0, "drywall")
    scene = builder.build(np.zeros((2, 2)), False)
    sim = RadarSimulator(RadarConfig.coloradar(), RadarSimParams(multipath=False, speckle_sigma=0.0))
    rng = np.random.default_rng(0)
    facing = sim.scatterers(scene, RigidTransform.from_yaw(0.0, (0.0, 0.0, 1.2)), np.zeros(3), rng)
    along = sim.scatterers(scene, RigidTransform.from_yaw(np.deg2rad(90.0), (0.0, 0.0, 1.2)), np.zeros(3), rng)
    # Amplitude x range removes the spherical spreading of a surface patch.
    normal = (np.abs(facing.departure[:, 1]) < math.sin(math.radians(5))) & (
        np.abs(facing.departure[:, 2]) < math.sin(math.radians(5))
    )
    near = (facing.amplitude * facing.range_m)[normal]
    # Looking along the wall: patches beyond 12 m are seen at more than 70 deg incidence.
    far = (along.amplitude * along.range_m)[(along.range_m > 12) & (along.range_m < 15.5)]
    assert near.size > 5 and far.size > 5
    assert np.median(near) > 10 * np.median(far)


def test_lidar_scan_has_the_os1_geometry_and_sees_floor_and_ceiling():
    scene = room_builder((20.0, 16.0), 3.0).build(np.zeros((2, 2)), False)
    lidar = LidarSimulator(LidarSimParams(dropout=0.0))
    pose = RigidTransform.from_yaw(0.3, (0.5, -0.5, 1.4))
    points = lidar.scan(scene, pose, np.random.default_rng(0))
    assert points.dtype == np.float32 and points.shape == (64 * 1024, 4)
    elevation = np.degrees(np.arctan2(points[:, 2], np.hypot(points[:, 0], points[:, 1])))
    assert elevation.max() < 16.8 and elevation.min() > -16.8
    world = pose.apply(points[:, :3].astype(np.float64))
    floor = np.abs(points[:, 2] + 1.4) < 0.08
    ceiling = np.abs(points[:, 2] - 1.6) < 0.08
    assert floor.sum() > 5000 and ceiling.sum() > 5000
    # Range noise (0.015 m along the ray) seen in the height of floor returns away from the walls.
    inner = floor & (np.abs(world[:, 0]) < 9.0) & (np.abs(world[:, 1]) < 7.0)
    expected = 0.015 * np.sqrt(np.mean(np.sin(np.radians(elevation[inner])) ** 2))
    assert np.std(points[inner, 2]) == pytest.approx(expected, rel=0.15)
    walls = ~floor & ~ceiling
    distance_to_wall = np.minimum(10.0 - np.abs(world[walls, 0]), 8.0 - np.abs(world[walls, 1]))
    assert np.mean(np.abs(distance_to_wall) < 0.06) > 0.99


@pytest.mark.parametrize("kind", SCENE_KINDS)
def test_scenes_are_reproducible_and_the_trajectory_stays_in_free_space(kind):
    scene = make_scene(kind, 3)
    again = make_scene(kind, 3)
    assert np.array_equal(scene.geometry.segments, again.geometry.segments)
    assert scene.geometry.segments.shape[0] > 20
    traj = Trajectory.along_path(scene.path, scene.path_closed, 20.0, np.random.default_rng(3), np.pi / 2)
    positions = traj.xy[::25]
    for p in positions:
        near = raycast.segments_near(scene.geometry, p, 0.25)
        tall = scene.geometry.segment_z[near, 0] < traj.z.mean()
        assert not np.any(tall), f"{kind}: trajectory passes within 0.25 m of a wall at {p}"


def test_sequence_is_deterministic_and_stamps_interleave():
    scene = make_scene("hallway", 5)
    a = SequenceSimulator(scene, 9, params=SequenceParams(num_frames=3))
    b = SequenceSimulator(make_scene("hallway", 5), 9, params=SequenceParams(num_frames=3))
    fa, fb = a.radar_frame(1), b.radar_frame(1)
    assert fa.stamp_ns == fb.stamp_ns and np.array_equal(fa.samples, fb.samples)
    assert not np.array_equal(fa.samples, a.radar_frame(2).samples)
    assert np.array_equal(a.lidar_scan(0).points, b.lidar_scan(0).points)
    assert np.all(np.diff(a.radar_times_s) > 0.05) and np.all(np.diff(a.lidar_times_s) > 0.05)
    cube = samples_to_cube(fa.samples, a.radar.config.waveform)
    assert cube.shape == (3, 4, 128, 128)
    stamps, positions, quats = a.ground_truth()
    assert stamps.dtype == np.int64 and positions.shape == (len(stamps), 3) and quats.shape == (len(stamps), 4)
    # The radar looks along the direction of travel (within the handheld sway).
    t = float(a.radar_times_s[1])
    heading = a.radar_pose(t).rotation[:2, 0]
    motion = a.radar_pose(t + 0.2).translation[:2] - a.radar_pose(t - 0.2).translation[:2]
    if np.linalg.norm(motion) > 0.05:
        assert np.dot(heading, motion / np.linalg.norm(motion)) > math.cos(math.radians(35))
