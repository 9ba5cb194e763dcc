"""The paper's reference RAH chain in plain numpy, for benchmarks and comparisons only.

As in Radar-Diffusion's ``RAmap``: Blackman window, 128-point range FFT, 128-point Doppler FFT
(shifted) with TDM velocity compensation, the virtual array filled from the antenna layout,
32-point azimuth and elevation FFTs, first/last 5 % of range bins zeroed, power summed over
elevation and Doppler, divided by its 30th percentile, 10 log10(P + 1). Output
``[range bin, azimuth bin]`` in the FFT's sin(theta) bins (not resampled).
"""

from __future__ import annotations

import numpy as np

from .config import AntennaLayout


def reference_rah(
    cube: np.ndarray,
    antenna: AntennaLayout,
    range_fft_size: int = 128,
    doppler_fft_size: int = 128,
    angle_fft_size: int = 32,
    crop_fraction: float = 0.05,
) -> np.ndarray:
    num_tx, num_rx, num_chirps, num_samples = cube.shape
    data = cube * np.blackman(num_samples).reshape(1, 1, 1, -1)
    range_fft = np.fft.fft(data, range_fft_size, axis=-1)
    doppler = np.fft.fftshift(np.fft.fft(range_fft, doppler_fft_size, axis=-2), axes=-2)
    cells = np.arange(-doppler_fft_size // 2, doppler_fft_size // 2)
    compensation = np.exp(-2j * np.pi * np.kron(np.arange(num_tx), cells) / (num_tx * doppler_fft_size))
    doppler = doppler * compensation.reshape(num_tx, 1, doppler_fft_size, 1)
    positions = antenna.virtual_positions.astype(int).reshape(num_tx, num_rx, 2)
    elevation_size = positions[..., 1].max() + 1
    azimuth_size = positions[..., 0].max() + 1
    virtual = np.zeros((elevation_size, azimuth_size, doppler_fft_size, range_fft_size), dtype=np.complex128)
    for t in range(num_tx):
        for r in range(num_rx):
            az, el = positions[t, r]
            virtual[el, az] += doppler[t, r]
    azimuth = np.fft.fftshift(np.fft.fft(virtual, angle_fft_size, axis=1), axes=1)
    elevation = np.fft.fftshift(np.fft.fft(azimuth, angle_fft_size, axis=0), axes=0)
    crop = int(range_fft_size * crop_fraction)
    elevation[..., :crop] = 0
    elevation[..., range_fft_size - crop :] = 0
    power = (np.abs(elevation) ** 2).sum(axis=(0, 2))
    power = power / np.quantile(power, 0.30)
    return (10 * np.log10(power + 1)).T
