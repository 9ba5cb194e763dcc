"""ColoRadar's own heatmaps: heatmap_cfg.txt, reader/writer round trip, bad input, ARPG's computation."""

import numpy as np
import pytest

from radar_diffusion_ros import resources
from radar_diffusion_ros.data.coloradar import (
    HeatmapConfig,
    HeatmapError,
    HeatmapReader,
    HeatmapWriter,
    cube_to_heatmap,
    write_calibration,
)
from radar_diffusion_ros.radar.coloradar_heatmap import doppler_bin_width_mps
from radar_diffusion_ros.radar.config import RadarConfig


def small_config(source="test"):
    return HeatmapConfig(2, 3, 4, 0.125, np.linspace(-1, 1, 4), np.array([-0.2, 0.0, 0.2]), source=source)


def test_packaged_heatmap_cfg_is_coloradars_binning():
    cfg = HeatmapConfig.packaged()
    assert cfg.shape == (16, 64, 64, 2) and cfg.num_bytes == 16 * 64 * 64 * 2 * 4
    assert cfg.azimuth_bins_rad[0] == pytest.approx(-1.33186280727) and cfg.azimuth_bins_rad[-1] > 1.33
    assert np.all(np.diff(cfg.azimuth_bins_rad) > 0) and np.all(np.diff(cfg.elevation_bins_rad) > 0)
    assert cfg.range_m[0] == pytest.approx(0.124905712903)  # FFT bin 1: ARPG drops DC


def test_heatmaps_round_trip_exactly(tmp_path):
    cfg = small_config()
    (tmp_path / "calib" / "single_chip").mkdir(parents=True)
    (tmp_path / "calib" / "single_chip" / "heatmap_cfg.txt").write_text(cfg.to_text())
    run = tmp_path / "sim_lab_run0"
    rng = np.random.default_rng(0)
    written = [rng.normal(size=cfg.shape).astype(np.float32) for _ in range(3)]
    stamps = [1_600_000_000_123_456_789 + i * 100_000_000 for i in range(3)]
    with HeatmapWriter(run, cfg) as writer:
        for stamp, heatmap in zip(stamps, written):
            writer.write(stamp, heatmap)
    assert (run / "single_chip" / "heatmaps" / "data" / "heatmap_2.bin").stat().st_size == cfg.num_bytes
    reader = HeatmapReader(run)  # finds <root>/calib/single_chip/heatmap_cfg.txt
    assert reader.config.shape == cfg.shape
    assert np.array_equal(reader.config.azimuth_bins_rad, cfg.azimuth_bins_rad)
    back = list(reader)
    assert [s for s, _ in back] == stamps
    assert all(np.array_equal(a, b) for (_, a), b in zip(back, written))
    # The file layout is [elevation][azimuth][range] x (intensity, doppler), float32 little-endian.
    raw = np.fromfile(run / "single_chip" / "heatmaps" / "data" / "heatmap_1.bin", dtype="<f4")
    e, a, r = 1, 2, 1
    assert raw[((e * cfg.num_azimuth_bins + a) * cfg.num_range_bins + r) * 2 + 1] == written[1][e, a, r, 1]


def test_bad_heatmap_input_gets_one_clear_error(tmp_path):
    cfg = small_config()
    write_calibration(tmp_path)  # the packaged (ColoRadar-size) heatmap_cfg.txt
    run = tmp_path / "run"
    with HeatmapWriter(run, cfg) as writer:
        writer.write(0, np.zeros(cfg.shape, np.float32))
        with pytest.raises(HeatmapError, match=r"shape \(3, 4, 2\)"):
            writer.write(1, np.zeros((3, 4, 2), np.float32))
    with pytest.raises(
        HeatmapError, match=r"heatmap_0.bin: 192 bytes, but .*heatmap_cfg.txt gives 16 elevation x 64 azimuth"
    ):
        HeatmapReader(run).heatmap(0)
    (tmp_path / "calib" / "single_chip" / "heatmap_cfg.txt").unlink()
    with pytest.raises(HeatmapError, match="no heatmap configuration"):
        HeatmapReader(run)
    with pytest.raises(HeatmapError, match="carries no ColoRadar heatmaps"):
        HeatmapReader(tmp_path / "elsewhere", cfg)
    bad = tmp_path / "heatmap_cfg.txt"
    bad.write_text(cfg.to_text().replace("num_azimuth_bins 4", "num_azimuth_bins 5"))
    with pytest.raises(HeatmapError, match="azimuth_bins has 4 values, num_azimuth_bins says 5"):
        HeatmapConfig.from_file(bad)
    bad.write_text("num_range_bins 2\n")
    with pytest.raises(HeatmapError, match="num_elevation_bins missing"):
        HeatmapConfig.from_file(bad)


def point_target_cube(config: RadarConfig, range_bin: int, sin_azimuth: float, doppler_bin: int) -> np.ndarray:
    """A cube built by hand from the FMCW formula, ColoRadar's convention exp(+j pi p sin(az))."""
    num_tx, num_rx, num_chirps, num_samples = config.waveform.cube_shape
    p = config.antenna.virtual_positions.reshape(num_tx, num_rx, 2)[..., 0]
    s, c = np.arange(num_samples), np.arange(num_chirps)
    beat = np.exp(2j * np.pi * range_bin * s / num_samples)
    chirp = np.exp(2j * np.pi * doppler_bin * c / num_chirps)
    array = np.exp(1j * np.pi * p * sin_azimuth)
    return (800.0 * array[:, :, None, None] * chirp[None, None, :, None] * beat).astype(np.complex64)


@pytest.mark.parametrize("fft_bin", [8, -11])
def test_point_target_lands_in_its_azimuth_range_and_doppler_bin(fft_bin):
    config = RadarConfig.coloradar(with_coupling=False)
    cfg = HeatmapConfig.packaged()
    sin_az = fft_bin / 32  # exactly on an azimuth FFT bin of the 64 beams
    cube = point_target_cube(config, range_bin=20, sin_azimuth=sin_az, doppler_bin=5)
    heatmap = cube_to_heatmap(cube, config, cfg, azimuth_sign=1)
    assert heatmap.shape == cfg.shape and heatmap.dtype == np.float32
    e, a, r = np.unravel_index(np.argmax(heatmap[..., 0]), cfg.shape[:3])
    assert a == 32 + fft_bin
    # azimuth_bins tabulate phases half a bin above the FFT bins: the target's table angle is within a bin.
    nearest = int(np.argmin(np.abs(cfg.azimuth_bins_rad - np.arcsin(sin_az))))
    assert abs(a - nearest) <= 1
    assert abs(cfg.azimuth_bins_rad[a] - np.arcsin(sin_az)) < np.max(np.diff(cfg.azimuth_bins_rad))
    assert np.sign(cfg.azimuth_bins_rad[a]) == np.sign(fft_bin)  # +az = left in ColoRadar data
    assert r == 19  # FFT bin 20 (DC dropped)
    assert e == 8  # boresight: the elevation bin just above 0
    assert heatmap[e, a, r, 1] == pytest.approx(5 * doppler_bin_width_mps(config), rel=1e-4)
    mirrored = cube_to_heatmap(cube, config, cfg, azimuth_sign=-1)
    assert np.unravel_index(np.argmax(mirrored[..., 0]), cfg.shape[:3])[1] == 32 - fft_bin


def test_heatmap_rejects_a_waveform_of_another_size():
    config = RadarConfig.coloradar(with_coupling=False)
    cfg = HeatmapConfig(
        32, 16, 64, 0.25, HeatmapConfig.packaged().azimuth_bins_rad, HeatmapConfig.packaged().elevation_bins_rad
    )
    with pytest.raises(HeatmapError, match="num_range_bins 32 needs 64 samples per chirp"):
        cube_to_heatmap(np.zeros(config.waveform.cube_shape, np.complex64), config, cfg)
    with pytest.raises(ValueError, match="must be"):
        cube_to_heatmap(
            np.zeros(config.waveform.cube_shape, np.complex64), config, HeatmapConfig.packaged(), azimuth_sign=0
        )


def test_packaged_heatmap_cfg_is_the_one_written_with_the_calibration(tmp_path):
    write_calibration(tmp_path)
    written = (tmp_path / "calib" / "single_chip" / "heatmap_cfg.txt").read_bytes()
    assert written == (resources.COLORADAR_SINGLE_CHIP_DIR / "heatmap_cfg.txt").read_bytes()


def test_simulated_export_run_carries_heatmaps_of_every_radar_frame(tmp_path):
    from radar_diffusion_ros.data.coloradar import RadarMessage, open_recording, read_timestamps
    from radar_diffusion_ros.data.frames import PrepareError, PrepareOptions
    from radar_diffusion_ros.sim.sources import SimulationPlan, simulate_recordings

    plan = SimulationPlan(kinds=("hallway",), sequences_per_kind=1, frames_per_sequence=2, seed=3)
    options = PrepareOptions(progress=False, preview=False)
    simulate_recordings(tmp_path / "root", plan, "export", options, heatmaps=True)
    run = tmp_path / "root" / "sim_hallway_run0"
    reader = HeatmapReader(run)
    assert reader.stamps_ns == read_timestamps(run / "single_chip" / "adc_samples" / "timestamps.txt")
    heatmaps = [h for _, h in reader]
    assert len(heatmaps) == 2 and all(np.all(np.isfinite(h)) and h[..., 0].max() > 0 for h in heatmaps)
    assert sum(isinstance(m, RadarMessage) for m in open_recording(run).messages()) == 2  # the run still reads
    with pytest.raises(PrepareError, match="export run folders only"):
        simulate_recordings(tmp_path / "bags", plan, "rosbag1", options, heatmaps=True)
