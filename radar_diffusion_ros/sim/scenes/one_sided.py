"""Shared pieces of the one-sided scene kinds: the side chosen by the seed and the path's frame.

These kinds put their structure on one side of the rig's path so that left and right can be
told apart (a mirrored radar or BEV convention fails on them): ``side`` is +1 for the left of the
direction of travel along the path (REP-103 +y when walking forward), -1 for the right.
"""

from __future__ import annotations

import numpy as np

from .shapes import random_curve


def choose_side(rng: np.random.Generator) -> int:
    """+1 (left) or -1 (right), with equal probability: the first draw of a one-sided scene."""
    return 1 if rng.random() < 0.5 else -1


def side_name(side: int) -> str:
    return "left" if side > 0 else "right"


def straight_path(rng: np.random.Generator, length_m: float, curvature_std: float) -> np.ndarray:
    """A gently curving open path from the origin along +x, waypoints every 0.5 m."""
    return random_curve(rng, length_m, 0.5, curvature_std)


def path_frame(path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit tangents and left normals of a polyline, per waypoint."""
    tangent = np.gradient(np.asarray(path, dtype=np.float64), axis=0)
    tangent /= np.maximum(np.hypot(*tangent.T), 1e-9)[:, None]
    return tangent, np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)


def extended(path: np.ndarray, margin_m: float) -> np.ndarray:
    """The path continued straight by ``margin_m`` before its start and after its end."""
    tangent, _ = path_frame(path)
    return np.vstack([path[0] - margin_m * tangent[0], path, path[-1] + margin_m * tangent[-1]])


def offset_curve(path: np.ndarray, offset_m: float) -> np.ndarray:
    """The polyline ``offset_m`` to the left (negative: right) of ``path``."""
    _, normal = path_frame(path)
    return path + offset_m * normal
