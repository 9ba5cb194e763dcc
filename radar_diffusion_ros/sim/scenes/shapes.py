"""Shape helpers shared by the scene kinds: polygons, polylines, smooth noise, free-space fields."""

from __future__ import annotations

import math

import contourpy
import numpy as np
from scipy import ndimage


def convex_ccw(polygon: np.ndarray) -> np.ndarray:
    polygon = np.asarray(polygon, dtype=np.float64)
    area = 0.5 * np.sum(polygon[:, 0] * np.roll(polygon[:, 1], -1) - np.roll(polygon[:, 0], -1) * polygon[:, 1])
    return polygon if area > 0 else polygon[::-1].copy()


def rectangle(center, size, yaw: float = 0.0) -> np.ndarray:
    cx, cy = center
    hx, hy = size[0] / 2, size[1] / 2
    corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    c, s = math.cos(yaw), math.sin(yaw)
    return corners @ np.array([[c, s], [-s, c]]) + [cx, cy]


def regular_polygon(center, radius: float, sides: int, rng: np.random.Generator | None = None, jitter: float = 0.0):
    angles = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    if rng is not None:
        angles = angles + rng.uniform(0, 2 * np.pi / sides)
    radii = np.full(sides, radius)
    if rng is not None and jitter > 0:
        radii = radius * (1 + rng.uniform(-jitter, jitter, sides))
    return np.stack([center[0] + radii * np.cos(angles), center[1] + radii * np.sin(angles)], axis=1)


def simplify_polyline(points: np.ndarray, tolerance: float) -> np.ndarray:
    """Ramer-Douglas-Peucker simplification (iterative)."""
    points = np.asarray(points, dtype=np.float64)
    n = len(points)
    if n < 3:
        return points
    keep = np.zeros(n, dtype=bool)
    keep[0] = keep[-1] = True
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        a, b = points[i], points[j]
        ab = b - a
        length = math.hypot(*ab)
        rel = points[i + 1 : j] - a
        if length < 1e-12:
            dist = np.hypot(rel[:, 0], rel[:, 1])
        else:
            dist = np.abs(rel[:, 0] * ab[1] - rel[:, 1] * ab[0]) / length
        k = int(np.argmax(dist))
        if dist[k] > tolerance:
            m = i + 1 + k
            keep[m] = True
            stack.append((i, m))
            stack.append((m, j))
    return points[keep]


def smooth_noise(shape, sigma_cells: float, rng: np.random.Generator) -> np.ndarray:
    """Gaussian-filtered white noise with unit standard deviation."""
    noise = ndimage.gaussian_filter(rng.standard_normal(shape), sigma_cells, mode="wrap")
    std = float(noise.std())
    return noise / std if std > 0 else noise


class FreeSpace:
    """A signed free-space field on a grid: positive inside rooms, corridors and tunnels."""

    def __init__(self, bounds, resolution_m: float):
        x0, y0, x1, y1 = bounds
        self.resolution_m = resolution_m
        self.xs = np.arange(x0, x1 + resolution_m, resolution_m)
        self.ys = np.arange(y0, y1 + resolution_m, resolution_m)
        self.xx, self.yy = np.meshgrid(self.xs, self.ys)
        self.field = np.full(self.xx.shape, -10.0)

    def add_rectangle(self, center, size, yaw: float = 0.0) -> None:
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = self.xx - center[0], self.yy - center[1]
        u, v = c * dx + s * dy, -s * dx + c * dy
        sdf = np.minimum(size[0] / 2 - np.abs(u), size[1] / 2 - np.abs(v))
        np.maximum(self.field, sdf, out=self.field)

    def subtract_rectangle(self, center, size, yaw: float = 0.0) -> None:
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = self.xx - center[0], self.yy - center[1]
        u, v = c * dx + s * dy, -s * dx + c * dy
        sdf = np.minimum(size[0] / 2 - np.abs(u), size[1] / 2 - np.abs(v))
        np.minimum(self.field, -sdf, out=self.field)

    def add_tube(self, polyline: np.ndarray, half_widths: np.ndarray) -> None:
        """Union with a tube of varying half width around a densely sampled polyline."""
        from scipy.spatial import cKDTree

        tree = cKDTree(polyline)
        pts = np.stack([self.xx.ravel(), self.yy.ravel()], axis=1)
        dist, idx = tree.query(pts, k=1, distance_upper_bound=float(np.max(half_widths)) + 3.0)
        inside = np.isfinite(dist)
        sdf = np.full(pts.shape[0], -10.0)
        sdf[inside] = np.asarray(half_widths)[idx[inside]] - dist[inside]
        np.maximum(self.field, sdf.reshape(self.field.shape), out=self.field)

    def roughen(self, amplitude_m: float, correlation_m: float, rng: np.random.Generator) -> None:
        if amplitude_m > 0:
            self.field += amplitude_m * smooth_noise(self.field.shape, correlation_m / self.resolution_m, rng)

    def value_at(self, xy: np.ndarray) -> np.ndarray:
        xy = np.atleast_2d(xy)
        i = np.clip(np.rint((xy[:, 1] - self.ys[0]) / self.resolution_m).astype(int), 0, len(self.ys) - 1)
        j = np.clip(np.rint((xy[:, 0] - self.xs[0]) / self.resolution_m).astype(int), 0, len(self.xs) - 1)
        return self.field[i, j]

    def boundaries(self, tolerance_m: float) -> list[np.ndarray]:
        generator = contourpy.contour_generator(
            x=self.xs, y=self.ys, z=self.field, line_type=contourpy.LineType.Separate
        )
        return [simplify_polyline(line, tolerance_m) for line in generator.lines(0.0) if len(line) >= 2]


def densify(polyline: np.ndarray, step_m: float, closed: bool = False) -> np.ndarray:
    pts = np.asarray(polyline, dtype=np.float64)
    if closed:
        pts = np.vstack([pts, pts[:1]])
    seg = np.hypot(*np.diff(pts, axis=0).T)
    s = np.concatenate([[0], np.cumsum(seg)])
    samples = np.arange(0, s[-1], step_m)
    out = np.stack([np.interp(samples, s, pts[:, 0]), np.interp(samples, s, pts[:, 1])], axis=1)
    return out if closed else np.vstack([out, pts[-1:]])


def random_curve(
    rng: np.random.Generator,
    length_m: float,
    step_m: float,
    curvature_std: float,
    start=(0.0, 0.0),
    heading: float = 0.0,
):
    n = max(2, int(length_m / step_m))
    turn = ndimage.gaussian_filter1d(rng.standard_normal(n), 8.0) * curvature_std * step_m * 8.0
    headings = heading + np.cumsum(turn)
    steps = np.stack([np.cos(headings), np.sin(headings)], axis=1) * step_m
    return np.vstack([[start], np.asarray(start) + np.cumsum(steps, axis=0)])
