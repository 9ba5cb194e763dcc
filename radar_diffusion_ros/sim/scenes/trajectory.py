"""Handheld trajectories of the rig's base frame along a scene's path."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from .shapes import densify


@dataclass
class Trajectory:
    """Pose of the rig's base frame over time, densely sampled; yaw-only orientation.

    The base yaw is chosen so that the radar (yawed ``radar_yaw_in_base_rad`` in the base) looks
    along the direction of travel, plus handheld sway.
    """

    times_s: np.ndarray
    xy: np.ndarray
    z: np.ndarray
    yaw_rad: np.ndarray

    def state(self, t_s: float) -> tuple[np.ndarray, float]:
        """Base position (3,) and yaw at ``t_s`` (linear interpolation, clamped)."""
        t = float(np.clip(t_s, self.times_s[0], self.times_s[-1]))
        x = np.interp(t, self.times_s, self.xy[:, 0])
        y = np.interp(t, self.times_s, self.xy[:, 1])
        z = np.interp(t, self.times_s, self.z)
        yaw = np.interp(t, self.times_s, self.yaw_rad)
        return np.array([x, y, z]), float(yaw)

    @property
    def duration_s(self) -> float:
        return float(self.times_s[-1] - self.times_s[0])

    @classmethod
    def along_path(
        cls,
        path: np.ndarray,
        closed: bool,
        duration_s: float,
        rng: np.random.Generator,
        radar_yaw_in_base_rad: float,
        speed_mps: float | None = None,
        dt_s: float = 0.01,
    ) -> Trajectory:
        dense = densify(path, 0.05, closed)
        sigma = 8.0  # samples (0.4 m)
        mode = "wrap" if closed else "nearest"
        smooth = np.stack([ndimage.gaussian_filter1d(dense[:, i], sigma, mode=mode) for i in range(2)], axis=1)
        if not closed:
            smooth[0], smooth[-1] = dense[0], dense[-1]
        seg = np.hypot(*np.diff(smooth, axis=0).T)
        s_nodes = np.concatenate([[0], np.cumsum(seg)])
        total = float(s_nodes[-1])
        tangent = np.gradient(smooth, axis=0)
        node_heading = np.unwrap(np.arctan2(tangent[:, 1], tangent[:, 0]))

        speed = speed_mps or rng.uniform(0.8, 1.5)
        times = np.arange(0.0, duration_s + 2 * dt_s, dt_s)
        n = times.size
        phase = rng.uniform(0, 2 * np.pi, 4)
        v = speed * (1 + 0.15 * np.sin(2 * np.pi * times / rng.uniform(5, 12) + phase[0]))
        # Occasional pauses (looking around).
        for _ in range(int(rng.integers(0, 3))):
            t0 = rng.uniform(0, duration_s)
            v *= 1 - 0.9 * np.exp(-(((times - t0) / rng.uniform(0.8, 2.0)) ** 2))
        s = np.empty(n)
        direction = np.empty(n)
        turn_offset = np.zeros(n)
        pos = rng.uniform(0.05, 0.6) * total if not closed else rng.uniform(0, total)
        sign = 1.0 if closed or rng.random() < 0.7 else -1.0
        turning = 0.0
        turn_duration = rng.uniform(2.5, 4.0)
        for k in range(n):
            if turning > 0:
                turning -= dt_s
                progress = 1 - max(turning, 0.0) / turn_duration
                turn_offset[k] = np.pi * (3 * progress**2 - 2 * progress**3) - np.pi
            else:
                pos += sign * v[k] * dt_s
                if not closed and (pos > total - 0.5 or pos < 0.5):
                    pos = min(max(pos, 0.5), total - 0.5)
                    sign = -sign
                    turning = turn_duration
                    turn_offset[k] = -np.pi
            s[k] = pos % total if closed else pos
            direction[k] = sign
        x = np.interp(s, s_nodes, smooth[:, 0])
        y = np.interp(s, s_nodes, smooth[:, 1])
        heading = np.interp(s, s_nodes, node_heading) + np.where(direction > 0, 0.0, np.pi) + turn_offset
        heading = np.unwrap(heading)
        # Lateral wander and handheld sway.
        lateral = 0.12 * np.sin(2 * np.pi * times / rng.uniform(6, 14) + phase[1])
        x = x - lateral * np.sin(heading)
        y = y + lateral * np.cos(heading)
        sway = np.deg2rad(rng.uniform(2, 6)) * np.sin(2 * np.pi * times / rng.uniform(2, 4) + phase[2])
        sway += np.deg2rad(rng.uniform(3, 10)) * np.sin(2 * np.pi * times / rng.uniform(6, 12) + phase[3])
        heading = ndimage.gaussian_filter1d(heading, 20, mode="nearest") + sway
        z = (
            rng.uniform(1.0, 1.5)
            + 0.015 * np.sin(2 * np.pi * 1.8 * times)
            + 0.04 * np.sin(2 * np.pi * times / 9 + phase[0])
        )
        return cls(times_s=times, xy=np.stack([x, y], axis=1), z=z, yaw_rad=heading - radar_yaw_in_base_rad)
