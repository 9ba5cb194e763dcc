"""Closed-form TDM-MIMO FMCW frames of point scatterers (for demos, examples and checks).

Beat phase ``2 pi (f0 tau + S tau t_s)`` with ``t_s = adc_start + n / fs``; ``tau = 2 R(t) / c``
minus each virtual element's path advance towards the scatterer's direction (elements placed as
``config.orientation`` mounts the array); the chirp of loop c
in TDM slot t starts at ``(c * num_tx + t) * chirp_period``. Synthesis is separable per scatterer
(fast time x slow time x virtual element; range migration over one frame, at most
v * 50 ms, is neglected), so it costs one small matrix product per virtual element.
"""

from __future__ import annotations

import numpy as np

from ..radar.config import SPEED_OF_LIGHT_MPS, RadarConfig


def point_scatterer_cube(
    config: RadarConfig,
    range_m: np.ndarray,
    azimuth_rad: np.ndarray,
    amplitude: np.ndarray,
    radial_velocity_mps: np.ndarray | None = None,
    elevation_rad: np.ndarray | None = None,
    noise_std: float = 0.0,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Complex cube ``[tx, rx, chirp, sample]`` (ADC units) of K point scatterers plus white noise."""
    wf, ant = config.waveform, config.antenna
    num_tx, num_rx, num_chirps, num_samples = wf.cube_shape
    range_m = np.atleast_1d(np.asarray(range_m, dtype=np.float64))
    k = range_m.size
    azimuth_rad = np.broadcast_to(np.asarray(azimuth_rad, dtype=np.float64), (k,))
    amplitude = np.broadcast_to(np.asarray(amplitude, dtype=np.complex128), (k,))
    velocity = (
        np.zeros(k)
        if radial_velocity_mps is None
        else np.broadcast_to(np.asarray(radial_velocity_mps, dtype=np.float64), (k,))
    )
    elevation = (
        np.zeros(k) if elevation_rad is None else np.broadcast_to(np.asarray(elevation_rad, dtype=np.float64), (k,))
    )
    c = SPEED_OF_LIGHT_MPS
    f0, slope = wf.start_frequency_hz, wf.frequency_slope_hz_per_s
    t_s = wf.adc_start_time_s + np.arange(num_samples) / wf.adc_sample_frequency_hz  # [N]
    # Virtual elements in the radar frame as the array is mounted (config.orientation): [tx, rx, 3].
    positions_m = config.orientation.element_positions_m(ant.virtual_positions, ant.element_spacing_m)
    positions_m = positions_m.reshape(num_tx, num_rx, 3)
    # Path advance of each virtual element towards each scatterer: [tx, rx, K].
    advance = positions_m[..., 1:2] * (np.sin(azimuth_rad) * np.cos(elevation)) + positions_m[..., 2:3] * np.sin(
        elevation
    )
    tau0 = 2 * range_m / c  # [K]
    # Fast time: range tone (and the small intra-chirp Doppler), per scatterer: [K, N].
    fast = np.exp(
        2j
        * np.pi
        * (
            slope * tau0[:, None] * t_s[None, :]
            + 2 * velocity[:, None] * (f0 + slope * t_s[None, :]) * t_s[None, :] / c
        )
    )
    cube = np.empty(wf.cube_shape, dtype=np.complex64)
    loops = np.arange(num_chirps)
    for t in range(num_tx):
        chirp_start = (loops * num_tx + t) * wf.chirp_period_s  # [C]
        # The range change from chirp to chirp advances the phase of every sample at the carrier of
        # that sample, f0 + slope t: at the sampling window's centre frequency, leaving out only the
        # range migration within a frame (under a range bin at the rig's speeds).
        slow = np.exp(2j * np.pi * wf.center_frequency_hz * 2 * velocity[None, :] * chirp_start[:, None] / c)  # [C, K]
        for r in range(num_rx):
            tau = tau0 - advance[t, r] / c
            element = amplitude * np.exp(2j * np.pi * f0 * (tau - tau0)) * np.exp(2j * np.pi * f0 * tau0)
            # Element-dependent delay also shifts the beat frequency slightly: include it exactly.
            fast_element = fast * np.exp(-2j * np.pi * slope * (advance[t, r] / c)[:, None] * t_s[None, :])
            cube[t, r] = (slow * element[None, :]) @ fast_element
    if noise_std > 0:
        rng = rng or np.random.default_rng()
        cube += (
            rng.normal(scale=noise_std, size=cube.shape) + 1j * rng.normal(scale=noise_std, size=cube.shape)
        ).astype(np.complex64)
    return cube
