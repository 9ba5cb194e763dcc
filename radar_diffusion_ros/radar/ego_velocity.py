"""The radar's own planar velocity from the Doppler of its detections (a static world seen moving).

A static target in direction ``theta`` (radar frame, azimuth from +x towards +y) seen by a radar
moving at ``v = (vx, vy)`` closes in at ``v . u``: its range rate is ``v_r = -(vx cos theta + vy sin
theta)``. With a few dozen detections from OS-CFAR's range-Doppler stage (Doppler refined between
bins), a RANSAC fit over pairs of detections rejects moving objects, multipath and aliased targets,
and a least-squares fit on the inliers gives ``v`` with its covariance (Kellner et al., "Instantaneous
ego-motion estimation using Doppler radar", ITSC 2013).

Sign convention: the Doppler FFT is a forward FFT over chirps, as the range FFT is over samples.
Range lies at positive beat frequencies (the dataset's range bins), which fixes the sign of the
carrier phase ``+2 pi f0 tau``; a receding target (growing ``tau``) therefore advances the phase
from chirp to chirp and lands in positive Doppler bins: positive radial velocity is receding.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np


class EgoVelocityError(ValueError):
    pass


@dataclass(frozen=True)
class EgoVelocityParams:
    min_detections: int = 8  # fewer: no estimate
    max_azimuth_deg: float = 60.0  # beyond, the array's azimuths are too coarse (and multipath gathers there)
    ransac_iterations: int = 60
    inlier_threshold_mps: float = 0.12  # about 3 Doppler bins of the ColoRadar waveform
    min_inlier_fraction: float = 0.4  # of the detections; fewer inliers: no estimate
    velocity_floor_mps: float = 0.02  # added to the fit's standard deviation (model errors: elevation, lever arm)
    seed: int = 0

    def __post_init__(self) -> None:
        if self.min_detections < 2 or self.ransac_iterations < 1:
            raise EgoVelocityError("min_detections must be >= 2 and ransac_iterations >= 1")
        if not 0.0 < self.max_azimuth_deg <= 90.0:
            raise EgoVelocityError(f"max_azimuth_deg must be in (0, 90], got {self.max_azimuth_deg!r}")
        for name in ("inlier_threshold_mps", "velocity_floor_mps"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise EgoVelocityError(f"{name} must be a non-negative number, got {value!r}")
        if not self.inlier_threshold_mps > 0:
            raise EgoVelocityError("inlier_threshold_mps must be positive")
        if not 0.0 < self.min_inlier_fraction <= 1.0:
            raise EgoVelocityError(f"min_inlier_fraction must be in (0, 1], got {self.min_inlier_fraction!r}")

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class EgoVelocity:
    """The radar's velocity over the ground, in the radar frame."""

    velocity_mps: np.ndarray  # (vx, vy)
    covariance: np.ndarray  # 2x2, (m/s)^2
    inliers: int
    detections: int


def doppler_velocity_mps(
    doppler_bin: np.ndarray, fft_size: int, wavelength_m: float, chirp_loop_period_s: float
) -> np.ndarray:
    """Radial velocity of (fractional) Doppler FFT bins in FFT order, wrapped to +-v_max; positive is receding."""
    if fft_size < 2 or not (wavelength_m > 0 and chirp_loop_period_s > 0):
        raise EgoVelocityError("Doppler bins need fft_size >= 2 and a positive wavelength and chirp loop period")
    signed = (np.asarray(doppler_bin, dtype=np.float64) + fft_size / 2) % fft_size - fft_size / 2
    return signed * wavelength_m / (2.0 * chirp_loop_period_s * fft_size)


def _fit(cos_sin: np.ndarray, radial_mps: np.ndarray) -> np.ndarray | None:
    """Least-squares ``v`` of ``v_r = -(cos_sin @ v)``; None when the directions do not span the plane."""
    normal = cos_sin.T @ cos_sin
    if np.linalg.cond(normal) > 1e8:
        return None
    return -np.linalg.solve(normal, cos_sin.T @ radial_mps)


def _pair_fits(cos_sin: np.ndarray, radial_mps: np.ndarray, pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact ``v`` through each pair of detections (Cramer's rule), and whether the pair spans the plane."""
    a, b = cos_sin[pairs[:, 0]], cos_sin[pairs[:, 1]]
    ra, rb = -radial_mps[pairs[:, 0]], -radial_mps[pairs[:, 1]]
    det = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]  # sin of the angle between the two directions
    ok = np.abs(det) > 1e-3
    safe = np.where(ok, det, 1.0)
    vx = (ra * b[:, 1] - rb * a[:, 1]) / safe
    vy = (a[:, 0] * rb - b[:, 0] * ra) / safe
    return np.column_stack([vx, vy]), ok


def estimate_ego_velocity(
    azimuth_rad: np.ndarray, radial_velocity_mps: np.ndarray, params: EgoVelocityParams | None = None
) -> EgoVelocity | None:
    """The radar's planar velocity from detections at ``azimuth_rad`` with range rates ``radial_velocity_mps``.

    None when there are too few detections, their directions are all alike, or no velocity explains
    enough of them (a scene that moves with the radar, or mostly moving targets).
    """
    p = params or EgoVelocityParams()
    azimuth_rad = np.asarray(azimuth_rad, dtype=np.float64).ravel()
    radial = np.asarray(radial_velocity_mps, dtype=np.float64).ravel()
    if azimuth_rad.shape != radial.shape:
        raise EgoVelocityError(f"{azimuth_rad.size} azimuths but {radial.size} radial velocities")
    finite = np.isfinite(azimuth_rad) & np.isfinite(radial) & (np.abs(azimuth_rad) <= np.deg2rad(p.max_azimuth_deg))
    azimuth_rad, radial = azimuth_rad[finite], radial[finite]
    n = azimuth_rad.size
    if n < p.min_detections:
        return None
    cos_sin = np.column_stack([np.cos(azimuth_rad), np.sin(azimuth_rad)])
    rng = np.random.default_rng(p.seed)
    first = rng.integers(0, n, p.ransac_iterations)
    pairs = np.column_stack([first, (first + rng.integers(1, n, p.ransac_iterations)) % n])  # distinct
    candidates, spans = _pair_fits(cos_sin, radial, pairs)
    inliers = np.abs(radial[None, :] + candidates @ cos_sin.T) <= p.inlier_threshold_mps  # [iterations, n]
    counts = np.where(spans, inliers.sum(axis=1), -1)
    best = inliers[int(np.argmax(counts))] if counts.max() > 0 else np.zeros(n, dtype=bool)
    if best.sum() < max(p.min_detections, p.min_inlier_fraction * n):
        return None
    velocity = _fit(cos_sin[best], radial[best])
    if velocity is None:
        return None
    # Refit once on the inliers of the refined velocity (RANSAC's pair fit is noisy).
    refined = np.abs(radial + cos_sin @ velocity) <= p.inlier_threshold_mps
    if refined.sum() >= max(p.min_detections, p.min_inlier_fraction * n):
        refit = _fit(cos_sin[refined], radial[refined])
        if refit is not None:
            velocity, best = refit, refined
    residual = radial[best] + cos_sin[best] @ velocity
    dof = max(int(best.sum()) - 2, 1)
    sigma2 = float(residual @ residual) / dof
    covariance = sigma2 * np.linalg.inv(cos_sin[best].T @ cos_sin[best]) + p.velocity_floor_mps**2 * np.eye(2)
    return EgoVelocity(velocity, covariance, int(best.sum()), n)
