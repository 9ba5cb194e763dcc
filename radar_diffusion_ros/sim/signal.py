"""Radar signal synthesis: the ADC cube of a set of point scatterers seen by the TDM-MIMO array.

Each scatterer contributes

    x[t, r, c, n] = a exp(j 2 pi (f0 + S t_s) tau),   t_s = adc_start + n / fs,
    tau = 2 (R + v (t_c + t_s)) / c - (p_tx . u_dep + p_rx . u_arr) / c,
    t_c = (c * num_tx + t) * chirp_period,

with antenna positions ``p`` in the radar frame (metres; where antenna_cfg's azimuth and elevation
axes point depends on the mounting, ``RadarConfig.orientation``: -y and -z on the ColoRadar rig) and
the unit vectors ``u`` of the departure and arrival directions in the radar frame. The simulator
gets its signs from the same mounting object as ``radar/rah.py``, so a simulated recording of either
mounting is read back correctly when the pipeline is configured with the same mounting. The sum over
scatterers is separable into BLAS products: for every (tx, rx) and block of chirps,
``cube = (slow-time phase x amplitude) @ (fast-time range tone)``; only the range migration within a
frame (R changing by v t_c in the fast-time term) is evaluated at the block's middle chirp. Antenna
coupling (a time signal whose windowed range FFT reproduces ``coupling_calib.txt``, so the RAH
builder's coupling removal cancels it) is synthesised here too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..radar.config import SPEED_OF_LIGHT_MPS, RadarConfig
from ..radar.rah import range_window

C = SPEED_OF_LIGHT_MPS


@dataclass
class Scatterers:
    """Radar scatterers in the radar frame: amplitude, half path length, its rate, directions."""

    amplitude: np.ndarray  # (K,) real >= 0, ADC counts per sample
    range_m: np.ndarray  # (K,) half of the round-trip path length at the frame start
    range_rate_mps: np.ndarray  # (K,)
    departure: np.ndarray  # (K, 3) unit vectors, radar frame
    arrival: np.ndarray  # (K, 3)

    @classmethod
    def empty(cls) -> Scatterers:
        return cls(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)))

    @classmethod
    def concatenate(cls, parts: list[Scatterers]) -> Scatterers:
        return cls(
            *(
                np.concatenate([getattr(p, f) for p in parts])
                for f in ("amplitude", "range_m", "range_rate_mps", "departure", "arrival")
            )
        )

    def __len__(self) -> int:
        return int(self.amplitude.size)

    def select(self, mask) -> Scatterers:
        return Scatterers(
            self.amplitude[mask],
            self.range_m[mask],
            self.range_rate_mps[mask],
            self.departure[mask],
            self.arrival[mask],
        )


def coupling_time_signal(config: RadarConfig) -> np.ndarray | None:
    """Complex fast-time signal ``[tx, rx, sample]`` whose windowed range FFT is the coupling signature.

    Least squares: the bins covered by ``coupling_calib.txt`` (FFT bins 1..64: ARPG drops the DC bin
    before subtracting it) match it (to < 0.2 ADC counts beyond the RAH's cropped first bins), bins
    from there to the cropped last 5 % stay empty, and the signal energy is lightly regularised. The
    DC bin and the last bins (negative beat frequencies of the DC leakage) are left free, as for
    real coupling.
    """
    if config.coupling is None:
        return None
    return _fit_coupling_signal(config)


def _fit_coupling_signal(config: RadarConfig) -> np.ndarray:
    wf, cp = config.waveform, config.coupling
    n = wf.num_adc_samples_per_chirp
    first = cp.first_range_bin
    bins = min(cp.num_range_bins, n - first)
    w = range_window(cp.window, n).astype(np.float64)
    dft = np.exp(-2j * np.pi * np.outer(np.arange(n), np.arange(n)) / n) * w[None, :]
    free_from = n - max(1, int(round(0.05 * n)))
    inside, outside = dft[first : first + bins], dft[first + bins : free_from]
    scale = float(np.real(np.trace(inside.conj().T @ inside))) / n
    normal = inside.conj().T @ inside + 10.0 * outside.conj().T @ outside + 1e-6 * scale / n * np.eye(n)
    target = cp.signature[:, :, :bins].reshape(-1, bins).T  # [bins, tx * rx]
    x = np.linalg.solve(normal, inside.conj().T @ target)
    return x.T.reshape(cp.num_tx, cp.num_rx, n).astype(np.complex64)


def antenna_positions_m(config: RadarConfig) -> tuple[np.ndarray, np.ndarray]:
    """tx and rx positions ``(N, 3)`` in metres in the radar frame (x = 0), as the array is mounted.

    ``config.orientation`` says along which radar-frame axes antenna_cfg's azimuth and elevation
    positions run (ColoRadar: -y and -z).
    """
    unit = config.antenna.element_spacing_m
    orientation = config.orientation
    return (
        orientation.element_positions_m(config.antenna.tx_positions, unit),
        orientation.element_positions_m(config.antenna.rx_positions, unit),
    )


def synthesize_cube(config: RadarConfig, scatterers: Scatterers, range_migration_blocks: int = 2) -> np.ndarray:
    """Noise-free complex cube ``[tx, rx, chirp, sample]`` (ADC counts) of the scatterers."""
    wf = config.waveform
    num_tx, num_rx, num_chirps, num_samples = wf.cube_shape
    cube = np.zeros(wf.cube_shape, dtype=np.complex64)
    if len(scatterers) == 0:
        return cube
    f0, slope, fs = wf.start_frequency_hz, wf.frequency_slope_hz_per_s, wf.adc_sample_frequency_hz
    t_adc = wf.adc_start_time_s
    f_start = f0 + slope * t_adc
    tx_pos, rx_pos = antenna_positions_m(config)
    r0 = scatterers.range_m
    v = scatterers.range_rate_mps
    amp32 = scatterers.amplitude.astype(np.float32)
    tau_tx = -(scatterers.departure @ tx_pos.T) / C  # [K, tx]
    tau_rx = -(scatterers.arrival @ rx_pos.T) / C  # [K, rx]
    tau0 = 2 * r0 / C + 2 * v * t_adc / C  # delay at the first ADC sample of the chirp starting at t = 0
    n = np.arange(num_samples, dtype=np.float32)
    n2 = (n.astype(np.float64) ** 2).astype(np.float32)
    beta = (2 * np.pi * slope * 2 * v / (fs * fs * C)).astype(np.float32)  # intra-chirp range migration
    blocks = max(1, min(int(range_migration_blocks), num_chirps))
    edges = np.linspace(0, num_chirps, blocks + 1).round().astype(int)
    loops = np.arange(num_chirps)
    two_pi = 2 * np.pi

    def tone(start_phase, step_phase, curvature=None) -> np.ndarray:
        """``exp(j (start + step n [+ curvature n^2]))`` as complex64 ``[K, N]``."""
        phase = (
            np.mod(start_phase, two_pi).astype(np.float32)[:, None]
            + step_phase.astype(np.float32)[:, None] * n[None, :]
        )
        if curvature is not None:
            phase += curvature[:, None] * n2[None, :]
        out = np.empty(phase.shape, dtype=np.complex64)
        np.cos(phase, out=out.real)
        np.sin(phase, out=out.imag)
        return out

    # The receive antenna's share of the delay: its own fast-time factor, shared by all tx and blocks.
    rx_tone = [tone(two_pi * f_start * tau_rx[:, r], two_pi * (slope / fs) * tau_rx[:, r]) for r in range(num_rx)]
    for t in range(num_tx):
        chirp_start = (loops * num_tx + t) * wf.chirp_period_s  # [C]
        # Slow time: carrier phase of the range change since the frame start (exact per chirp).
        slow_phase = np.mod(two_pi * f_start * 2 * np.outer(chirp_start, v) / C, two_pi).astype(np.float32)
        slow = np.empty(slow_phase.shape, dtype=np.complex64)  # [C, K]
        np.cos(slow_phase, out=slow.real)
        np.sin(slow_phase, out=slow.imag)
        slow *= amp32[None, :]
        tau = tau0 + tau_tx[:, t]
        for b in range(blocks):
            c0, c1 = edges[b], edges[b + 1]
            t_mid = ((c0 + c1 - 1) / 2 * num_tx + t) * wf.chirp_period_s
            step = two_pi * (slope / fs) * (tau + 2 * v * t_mid / C) + two_pi * f_start * 2 * v / (fs * C)
            tx_tone = tone(two_pi * f_start * tau, step, beta)
            for r in range(num_rx):
                cube[t, r, c0:c1] = slow[c0:c1] @ (tx_tone * rx_tone[r])
    return cube
