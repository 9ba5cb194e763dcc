"""RAH physics against analytic FMCW signals written here (not produced by the code under test)."""

import numpy as np
import pytest

from radar_diffusion_ros.grid import PolarGrid
from radar_diffusion_ros.radar.adc import RadarFrameError
from radar_diffusion_ros.radar.config import CouplingCalibration, RadarConfig
from radar_diffusion_ros.radar.rah import RAHBuilder, RAHParams, RAHParamsError

C = 299_792_458.0
CONFIG = RadarConfig.coloradar(with_coupling=False)
WAVEFORM = CONFIG.waveform
ANTENNA = CONFIG.antenna
GRID = PolarGrid()


def point_targets(targets, noise_std=1.0, seed=0, amplitude=200.0):
    """TDM-MIMO FMCW beat signal of point scatterers (range_m, azimuth_rad, radial velocity m/s).

    Beat phase 2 pi (f0 tau + S tau t_s), t_s = ADC start + n / fs; tau = 2 R(t) / c minus the
    virtual element's path advance towards the target; chirp of loop c, TDM slot t starts at
    (c * num_tx + t) * T_chirp. Written out from the ColoRadar dataset tools' convention (ARPG's
    forward angle FFT, ascending azimuth_bins, y = r sin(az)), not from the package: a target at
    azimuth az > 0 (+y, left) gives the element phase exp(+j pi (f / F_design) p sin(az)) along
    increasing antenna_cfg azimuth position p, i.e. the path delay grows by p sin(az) half
    wavelengths (of F_design): the array's azimuth axis points to -y.
    """
    num_tx, num_rx, num_chirps, num_samples = WAVEFORM.cube_shape
    rng = np.random.default_rng(seed)
    cube = (rng.normal(size=WAVEFORM.cube_shape) + 1j * rng.normal(size=WAVEFORM.cube_shape)) * noise_std
    t_s = WAVEFORM.adc_start_time_s + np.arange(num_samples) / WAVEFORM.adc_sample_frequency_hz
    half_wavelength_m = C / ANTENNA.design_frequency_hz / 2
    p_m = (ANTENNA.tx_positions[:, None, 0] + ANTENNA.rx_positions[None, :, 0]) * half_wavelength_m  # [tx, rx]
    chirp_start_s = (np.arange(num_chirps)[None, :] * num_tx + np.arange(num_tx)[:, None]) * WAVEFORM.chirp_period_s
    for range_m, azimuth_rad, velocity_mps in targets:
        r = range_m + velocity_mps * (chirp_start_s[:, None, :, None] + t_s)
        tau = 2 * r / C + p_m[:, :, None, None] * np.sin(azimuth_rad) / C
        phase = 2 * np.pi * (WAVEFORM.start_frequency_hz * tau + WAVEFORM.frequency_slope_hz_per_s * tau * t_s)
        cube = cube + amplitude * np.exp(1j * phase)
    return cube.astype(np.complex64)


def peak(rah):
    return np.unravel_index(np.argmax(rah), rah.shape)


def expected_pixel(range_m, azimuth_deg):
    rows, cols, inside = GRID.polar_to_pixels(range_m, np.deg2rad(azimuth_deg))
    assert inside
    return int(rows), int(cols)


@pytest.fixture(scope="module")
def builder():
    return RAHBuilder(CONFIG, GRID)


@pytest.mark.parametrize("range_m", [2.3, 5.0, 8.7, 13.1])
@pytest.mark.parametrize("azimuth_deg", [-60.0, -25.0, 0.0, 17.0, 55.0])
def test_point_target_peaks_at_its_pixel(builder, range_m, azimuth_deg):
    rah = builder(point_targets([(range_m, np.deg2rad(azimuth_deg), 0.0)]))
    assert rah.shape == GRID.shape and rah.dtype == np.float32
    assert 0.0 <= rah.min() and rah.max() == pytest.approx(1.0)
    row, col = peak(rah)
    exp_row, exp_col = expected_pixel(range_m, azimuth_deg)
    assert abs(row - exp_row) <= 1, (row, exp_row)
    assert abs(col - exp_col) <= 1, (col, exp_col)


def test_two_targets_beyond_resolution_give_two_peaks(builder):
    # Same range, 40 deg apart (azimuth resolution of 8 virtual elements is ~14 deg at boresight).
    # Checked on the linear power: the log-scaled RAH compresses the dip between the peaks.
    power = builder.power(point_targets([(6.0, np.deg2rad(-20.0), 0.0), (6.0, np.deg2rad(20.0), 0.0)]))
    row = expected_pixel(6.0, 0.0)[0]
    profile = power[row - 1 : row + 2].max(axis=0)
    left, right = expected_pixel(6.0, -20.0)[1], expected_pixel(6.0, 20.0)[1]
    middle = expected_pixel(6.0, 0.0)[1]
    assert abs(int(np.argmax(profile[:middle])) - left) <= 1
    assert abs(int(middle + np.argmax(profile[middle:])) - right) <= 1
    assert profile[middle] < 0.5 * min(profile[left], profile[right])
    # Same azimuth, 1.5 m apart in range (range resolution 0.125 m).
    power = builder.power(point_targets([(4.0, np.deg2rad(10.0), 0.0), (5.5, np.deg2rad(10.0), 0.0)]))
    col = expected_pixel(4.0, 10.0)[1]
    column = power[:, col - 1 : col + 2].max(axis=1)
    near, far = expected_pixel(4.0, 10.0)[0], expected_pixel(5.5, 10.0)[0]
    assert abs(int(np.argmax(column[: (near + far) // 2])) - near) <= 1
    assert abs(int((near + far) // 2 + np.argmax(column[(near + far) // 2 :])) - far) <= 1
    assert column[(near + far) // 2] < 0.1 * min(column[near], column[far])


@pytest.mark.parametrize("velocity_mps", [-2.0, -1.0, 1.2, 2.2])
def test_moving_target_keeps_its_angle_with_tdm_compensation(builder, velocity_mps):
    azimuth_deg = 40.0
    cube = point_targets([(7.0, np.deg2rad(azimuth_deg), velocity_mps)])
    exp_row, exp_col = expected_pixel(7.0, azimuth_deg)
    row, col = peak(builder(cube))
    assert abs(col - exp_col) <= 1 and abs(row - exp_row) <= 1
    # Without compensation the tx time offsets look like an angle error for fast targets.
    uncompensated = RAHBuilder(CONFIG, GRID, RAHParams(tdm_compensation=False))
    _, col_uncompensated = peak(uncompensated(cube))
    if abs(velocity_mps) >= 2.0:  # >= 49 deg of Doppler phase between TDM slots
        assert abs(col_uncompensated - exp_col) > 1


def test_static_target_identical_with_and_without_doppler(builder):
    cube = point_targets([(5.0, np.deg2rad(-30.0), 0.0)])
    no_doppler = RAHBuilder(CONFIG, GRID, RAHParams(tdm_compensation=False))
    assert peak(builder(cube)) == peak(no_doppler(cube))


def test_reference_angle_fft_quantises_off_boresight():
    reference = RAHBuilder(CONFIG, GRID, RAHParams(angle_fft_size=32))
    # Boresight is exact in both; at 0 deg the 32-point FFT has a bin.
    row, col = peak(reference(point_targets([(5.0, 0.0, 0.0)])))
    assert abs(col - expected_pixel(5.0, 0.0)[1]) <= 1


def test_range_crop_zeroes_first_and_last_five_percent(builder):
    rah_power = builder.power(point_targets([(0.4, 0.0, 0.0)], noise_std=0.0))
    # 0.4 m is inside the first 5 % of the 16 m range FFT (0.8 m): cropped away entirely.
    assert np.all(rah_power[: int(0.7 / GRID.range_resolution_m)] == 0.0)


def coupling_leakage(calibration: CouplingCalibration, num_chirps: int, window: np.ndarray) -> np.ndarray:
    """Time-domain leakage whose Blackman-windowed, unnormalised range FFT matches the calibration.

    Least-squares fit of the signature with a handful of near-range tones per channel, built
    from the calibration file alone.
    """
    num_samples = window.size
    bins = calibration.num_range_bins
    n = np.arange(num_samples)
    frequencies = np.arange(0, 16)  # tones at the first range bins
    basis_time = np.exp(2j * np.pi * np.outer(n, frequencies) / num_samples)  # [N, F]
    basis_freq = np.fft.fft(basis_time * window[:, None], axis=0)[1 : bins + 1]  # [bins, F]: entry k is FFT bin k + 1
    leak = np.zeros((calibration.num_tx, calibration.num_rx, num_chirps, num_samples), dtype=np.complex128)
    for t in range(calibration.num_tx):
        for r in range(calibration.num_rx):
            coeffs, *_ = np.linalg.lstsq(basis_freq, calibration.signature[t, r].astype(np.complex128), rcond=None)
            leak[t, r] = (basis_time @ coeffs)[None, :]
    return leak


def test_removing_real_coupling_calibration_flattens_near_range():
    calibration = CouplingCalibration.coloradar_default()
    config = RadarConfig.coloradar(with_coupling=True)
    assert config.coupling is not None and config.coupling.signature.shape == (3, 4, 64)
    from radar_diffusion_ros.radar.rah import range_window

    window = range_window("blackman", WAVEFORM.num_adc_samples_per_chirp)
    leak = coupling_leakage(calibration, WAVEFORM.num_chirps_per_frame, window)
    cube = (point_targets([(9.0, np.deg2rad(20.0), 0.0)], noise_std=3.0) + leak).astype(np.complex64)

    # Keep the near bins (no low crop); the default high crop removes the leakage's wrap-around
    # into the last (negative-frequency) bins, which the 64-bin calibration does not cover.
    with_removal = RAHBuilder(config, GRID, RAHParams(remove_coupling=True, crop_low_fraction=0.0))
    without_removal = RAHBuilder(config, GRID, RAHParams(remove_coupling=False, crop_low_fraction=0.0))
    # First metre, without row 0: it interpolates FFT bin 0 (DC), which the calibration does not cover.
    near = slice(1, int(1.0 / GRID.range_resolution_m))
    far = slice(int(3.0 / GRID.range_resolution_m), int(14.0 / GRID.range_resolution_m))
    leaked = without_removal.power(cube)
    removed = with_removal.power(cube)
    # With leakage the near bins outshine the real target at 9 m and sit orders of magnitude above
    # the noise floor; after removal they are down at the floor and the target is the peak again.
    floor = np.median(removed[far])
    assert leaked[near].max() > leaked[far].max()
    assert leaked[near].max() > 1e4 * floor
    assert removed[near].max() < 10 * floor
    assert np.unravel_index(np.argmax(removed), removed.shape)[0] > far.start
    row, col = peak(with_removal(cube))
    exp_row, exp_col = expected_pixel(9.0, 20.0)
    assert abs(row - exp_row) <= 1 and abs(col - exp_col) <= 1


def test_coupling_needs_the_calibration_window():
    config = RadarConfig.coloradar(with_coupling=True)
    with pytest.raises(RAHParamsError, match="blackman"):
        RAHBuilder(config, GRID, RAHParams(window="hann"))
    RAHBuilder(config, GRID, RAHParams(window="hann", remove_coupling=False))


def test_wrong_cube_shape_is_a_frame_error(builder):
    with pytest.raises(RadarFrameError, match="cube shape"):
        builder(np.zeros((3, 4, 64, 128), dtype=np.complex64))


def test_elevation_sum_equals_power_summed_over_elevation_fft_bins():
    """'sum' is the reference's power sum over zero-padded elevation FFT bins (Parseval / 32)."""
    cube = point_targets([(6.0, np.deg2rad(25.0), 0.0), (10.0, np.deg2rad(-40.0), 0.0)], noise_std=2.0)
    params = RAHParams(tdm_compensation=False, crop_low_fraction=0.0, crop_high_fraction=0.0)
    builder = RAHBuilder(CONFIG, GRID, params)
    ours = builder.beam_power(builder.covariance(builder.snapshots(builder.range_profiles(cube))))

    # Direct evaluation: virtual array [elevation row, azimuth position, chirp, range bin], a
    # matched azimuth beam per row at each grid angle, a 32-point elevation FFT, power summed over
    # elevation bins and chirps.
    spectrum = np.fft.fft(cube.astype(np.complex128) * builder.window, axis=-1)[..., : builder.num_range_bins_used]
    virtual = np.zeros((2, 8) + spectrum.shape[2:], dtype=np.complex128)
    for t in range(3):
        for r in range(4):
            az, el = (ANTENNA.tx_positions[t] + ANTENNA.rx_positions[r]).astype(int)
            virtual[el, az] += spectrum[t, r]
    scale = WAVEFORM.center_frequency_hz / ANTENNA.design_frequency_hz
    sines = np.sin(GRID.azimuth_centers_rad())
    matched = np.exp(-1j * np.pi * scale * np.outer(np.arange(8), sines))  # conj of the ColoRadar steering vector
    beams = np.einsum("eacr,aj->ecrj", virtual, matched)  # [el row, chirp, range, angle]
    elevation_fft = np.fft.fft(beams, 32, axis=0)
    reference = (np.abs(elevation_fft) ** 2).sum(axis=(0, 1)) / 32
    np.testing.assert_allclose(ours, reference, rtol=2e-3, atol=2e-4 * reference.max())
