"""An FMCW frame generator written from the ColoRadar dataset tools' convention, not from the package.

ARPG's processing of ColoRadar's single-chip frames (the dataset's own heatmaps and point clouds):
int16 samples are I + jQ, ordered [tx][rx][chirp][sample]; range, Doppler and angle FFTs are
forward FFTs; virtual elements sit at their antenna_cfg.txt positions; the angle spectrum is
fft-shifted so columns ascend with the bin and the heatmap_cfg.txt azimuth_bins ascend; points use
y = r cos(el) sin(az). A forward FFT peaks where the element phase advances by +2 pi k / N per
element, so a target at azimuth az > 0 (+y, the left) has the element phase
exp(+j pi (f / F_design) p sin(az)) along increasing azimuth position p. That is what this
generator writes, for static point scatterers, with nothing taken from radar_diffusion_ros except
the calibration files' numbers (read here by hand).
"""

from __future__ import annotations

import numpy as np

from radar_diffusion_ros import resources

C_MPS = 299_792_458.0


def _key_values(path) -> dict[str, list[str]]:
    values = {}
    for line in open(path).read().splitlines():
        tokens = line.split()
        if tokens:
            values.setdefault(tokens[0], []).append(tokens[1:])
    return values


def waveform() -> dict[str, float]:
    values = _key_values(resources.DEFAULT_WAVEFORM_CFG)
    return {k: float(v[0][0]) for k, v in values.items()}


def virtual_azimuth_positions() -> tuple[np.ndarray, float]:
    """Azimuth position (half wavelengths of F_design) of every [tx][rx] pair, and F_design in Hz."""
    values = _key_values(resources.DEFAULT_ANTENNA_CFG)
    rx = {int(v[0]): float(v[1]) for v in values["rx"]}
    tx = {int(v[0]): float(v[1]) for v in values["tx"]}
    positions = np.array([[tx[t] + rx[r] for r in sorted(rx)] for t in sorted(tx)])
    return positions, float(values["F_design"][0][0]) * 1e9


def point_scatterer_samples(
    targets: list[tuple[float, float, float]], noise_std: float = 2.0, seed: int = 0
) -> np.ndarray:
    """int16 ``samples`` of static scatterers ``(range_m, azimuth_rad, amplitude)`` in ColoRadar's convention."""
    wf = waveform()
    num_tx, num_rx = int(wf["num_tx"]), int(wf["num_rx"])
    num_chirps, num_samples = int(wf["num_chirps_per_frame"]), int(wf["num_adc_samples_per_chirp"])
    fs, slope, f0 = wf["adc_sample_frequency"], wf["frequency_slope"], wf["start_frequency"]
    f_center = f0 + slope * (wf["adc_start_time"] + num_samples / fs / 2)
    positions, f_design = virtual_azimuth_positions()
    n = np.arange(num_samples)
    cube = np.zeros((num_tx, num_rx, num_chirps, num_samples), dtype=np.complex128)
    for range_m, azimuth_rad, amplitude in targets:
        beat_hz = 2 * slope * range_m / C_MPS
        fast = np.exp(2j * np.pi * (beat_hz * n / fs + 2 * f0 * range_m / C_MPS))
        element = np.exp(1j * np.pi * (f_center / f_design) * positions * np.sin(azimuth_rad))  # [tx, rx]
        cube += amplitude * element[:, :, None, None] * fast[None, None, None, :]
    rng = np.random.default_rng(seed)
    cube += rng.normal(scale=noise_std, size=cube.shape) + 1j * rng.normal(scale=noise_std, size=cube.shape)
    samples = np.empty(cube.shape + (2,), dtype=np.float64)
    samples[..., 0], samples[..., 1] = cube.real, cube.imag
    return np.clip(np.round(samples), -32768, 32767).astype(np.int16).reshape(-1)


def wall_targets(y_m: float, x_from_m: float = 1.5, x_to_m: float = 10.0, spacing_m: float = 0.08):
    """Scatterers along a wall parallel to x at lateral offset ``y_m`` (> 0: the radar's left)."""
    x = np.arange(x_from_m, x_to_m, spacing_m)
    r = np.hypot(x, y_m)
    return [(float(ri), float(np.arctan2(y_m, xi)), 3000.0 / ri) for xi, ri in zip(x, r)]
