"""Scenes and the builder that the scene kinds use to place walls, prisms and point features."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..raycast import SceneGeometry
from .materials import MATERIAL_INDEX
from .shapes import FreeSpace, convex_ccw, rectangle, regular_polygon


@dataclass
class Feature:
    """A vertical line target (pole, leg, corner, post) of radar cross-section ``rcs_m2``."""

    xy: tuple[float, float]
    z_range: tuple[float, float]
    rcs_m2: float
    radius_m: float = 0.0


@dataclass
class Scene:
    kind: str
    geometry: SceneGeometry
    segment_mirror: np.ndarray  # (S,) bool: long flat walls that act as multipath mirrors
    features_xy: np.ndarray  # (F, 2)
    features_z: np.ndarray  # (F, 2)
    features_rcs_m2: np.ndarray  # (F,)
    features_radius_m: np.ndarray  # (F,)
    path: np.ndarray  # (P, 2) free-space waypoints for the trajectory
    path_closed: bool
    variant: str = ""
    seed: int = 0
    info: dict = field(default_factory=dict)

    @property
    def ceiling_z(self) -> float | None:
        return self.geometry.ceiling_z

    def describe(self) -> dict:
        return {
            "kind": self.kind,
            "variant": self.variant,
            "seed": self.seed,
            "segments": int(self.geometry.segments.shape[0]),
            "slabs": len(self.geometry.slab_polygons),
            "features": int(self.features_xy.shape[0]),
            "ceiling_z": self.ceiling_z,
            **self.info,
        }


class SceneBuilder:
    def __init__(
        self, kind: str, rng: np.random.Generator, ceiling_z: float | None, floor: str, ceiling: str = "ceiling"
    ):
        self.kind = kind
        self.rng = rng
        self.ceiling_z = ceiling_z
        self.floor_material = MATERIAL_INDEX[floor]
        self.ceiling_material = MATERIAL_INDEX[ceiling]
        self.segments: list[tuple[float, float, float, float]] = []
        self.segment_z: list[tuple[float, float]] = []
        self.segment_material: list[int] = []
        self.segment_mirror: list[bool] = []
        self.slab_polygons: list[np.ndarray] = []
        self.slab_z: list[tuple[float, float]] = []
        self.slab_material: list[int] = []
        self.features: list[Feature] = []
        self.obstacles: list[tuple[np.ndarray, float]] = []  # (centre, radius) of placed objects
        self.info: dict = {}

    @property
    def top_z(self) -> float:
        return self.ceiling_z if self.ceiling_z is not None else 30.0

    def wall(self, polyline, z0: float, z1: float, material: str, mirror: bool = False, closed: bool = False) -> None:
        pts = np.asarray(polyline, dtype=np.float64)
        if closed and not np.allclose(pts[0], pts[-1]):
            pts = np.vstack([pts, pts[:1]])
        for a, b in zip(pts[:-1], pts[1:]):
            if math.hypot(*(b - a)) < 1e-6:
                continue
            self.segments.append((a[0], a[1], b[0], b[1]))
            self.segment_z.append((z0, z1))
            self.segment_material.append(MATERIAL_INDEX[material])
            self.segment_mirror.append(mirror and math.hypot(*(b - a)) >= 1.0)

    def prism(self, polygon, z0: float, z1: float, material: str, faces: bool = True) -> None:
        """A convex vertical prism: side walls plus top and bottom faces (when not at floor/ceiling)."""
        polygon = convex_ccw(polygon)
        self.wall(polygon, z0, z1, material, closed=True)
        if faces and (z0 > 1e-3 or z1 < self.top_z - 1e-3):
            self.slab_polygons.append(polygon)
            self.slab_z.append((z0, z1))
            self.slab_material.append(MATERIAL_INDEX[material])
        c = polygon.mean(axis=0)
        self.obstacles.append((c, float(np.max(np.hypot(*(polygon - c).T)))))

    def box(self, center, size, z0: float, z1: float, material: str, yaw: float = 0.0) -> None:
        self.prism(rectangle(center, size, yaw), z0, z1, material)

    def cylinder(
        self, center, radius: float, z0: float, z1: float, material: str, sides: int = 8, rcs: float | None = None
    ):
        self.prism(regular_polygon(center, radius, sides, self.rng), z0, z1, material)
        if rcs:
            self.feature(center, z0, z1, rcs, radius)

    def feature(self, xy, z0: float, z1: float, rcs_m2: float, radius_m: float = 0.0) -> None:
        self.features.append(Feature((float(xy[0]), float(xy[1])), (z0, z1), rcs_m2, radius_m))

    def table(self, center, size, yaw: float, top_z: float, material: str = "wood", legs: str = "metal") -> None:
        self.box(center, size, top_z - 0.04, top_z, material, yaw)
        c, s = math.cos(yaw), math.sin(yaw)
        for sx in (-1, 1):
            for sy in (-1, 1):
                u, v = sx * (size[0] / 2 - 0.05), sy * (size[1] / 2 - 0.05)
                xy = (center[0] + c * u - s * v, center[1] + s * u + c * v)
                self.box(xy, (0.04, 0.04), 0.0, top_z - 0.04, legs)
                self.feature(xy, 0.0, top_z - 0.04, 0.08, 0.03)

    def chair(self, center, yaw: float) -> None:
        self.box(center, (0.45, 0.45), 0.42, 0.47, "plastic", yaw)
        back = (center[0] - 0.2 * math.cos(yaw), center[1] - 0.2 * math.sin(yaw))
        self.box(back, (0.05, 0.42), 0.47, 0.9, "plastic", yaw)
        self.feature(center, 0.0, 0.42, 0.05, 0.03)

    def clear_of(self, xy, radius: float, path: np.ndarray | None, path_clearance: float) -> bool:
        xy = np.asarray(xy, dtype=np.float64)
        for c, r in self.obstacles:
            if math.hypot(*(xy - c)) < r + radius + 0.05:
                return False
        if path is not None and len(path):
            if np.min(np.hypot(*(path - xy).T)) < radius + path_clearance:
                return False
        return True

    def walls_from(
        self, space: FreeSpace, z0: float, z1: float, material: str, tolerance_m: float, mirror: bool
    ) -> None:
        for line in space.boundaries(tolerance_m):
            self.wall(line, z0, z1, material, mirror=mirror)

    def corner_features(self, space: FreeSpace, concave_rcs: float, convex_rcs: float, z1: float) -> None:
        """Dihedral (inside) and edge (outside) corners of the free-space boundary."""
        probe = 2.5 * space.resolution_m
        for line in space.boundaries(0.03):
            if len(line) < 3:
                continue
            closed = np.allclose(line[0], line[-1])
            pts = line[:-1] if closed else line
            n = len(pts)
            for i in range(n) if closed else range(1, n - 1):
                a, b, c = pts[i - 1], pts[i], pts[(i + 1) % n]
                d1, d2 = b - a, c - b
                l1, l2 = math.hypot(*d1), math.hypot(*d2)
                if l1 < 0.2 or l2 < 0.2:
                    continue
                turn = math.degrees(math.acos(np.clip(np.dot(d1, d2) / (l1 * l2), -1, 1)))
                if turn < 60:
                    continue
                offsets = np.array([[probe, probe], [probe, -probe], [-probe, probe], [-probe, -probe]])
                free = int(np.sum(space.value_at(b + offsets) > 0))
                if free == 1:
                    self.feature(b, 0.0, z1, concave_rcs, 0.05)
                elif free == 3:
                    self.feature(b, 0.0, z1, convex_rcs, 0.05)

    def ceiling_fixtures(self, space: FreeSpace, spacing_m: float, median_rcs_m2: float) -> None:
        """Small strong scatterers just under the ceiling (lights, ducts, sprinklers, rock bolts).

        The LiDAR target loses them with the ceiling, the radar sees them within its elevation beam.
        """
        if self.ceiling_z is None:
            return
        xs = np.arange(space.xs[0], space.xs[-1], spacing_m)
        ys = np.arange(space.ys[0], space.ys[-1], spacing_m)
        grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
        grid = grid + self.rng.uniform(-0.4, 0.4, grid.shape) * spacing_m
        inside = grid[space.value_at(grid) > 0.3]
        for xy in inside:
            z = self.ceiling_z - self.rng.uniform(0.02, 0.3)
            self.feature(xy, z, z, float(median_rcs_m2 * self.rng.lognormal(0.0, 1.0)), 0.05)

    def build(self, path: np.ndarray, closed: bool, variant: str = "", seed: int = 0) -> Scene:
        geometry = SceneGeometry(
            segments=np.array(self.segments, dtype=np.float64).reshape(-1, 4),
            segment_z=np.array(self.segment_z, dtype=np.float64).reshape(-1, 2),
            segment_material=np.array(self.segment_material, dtype=np.int64),
            slab_polygons=self.slab_polygons,
            slab_z=np.array(self.slab_z, dtype=np.float64).reshape(-1, 2),
            slab_material=np.array(self.slab_material, dtype=np.int64),
            floor_z=0.0,
            ceiling_z=self.ceiling_z,
            floor_material=self.floor_material,
            ceiling_material=self.ceiling_material,
        )
        f = self.features
        return Scene(
            kind=self.kind,
            geometry=geometry,
            segment_mirror=np.array(self.segment_mirror, dtype=bool),
            features_xy=np.array([x.xy for x in f], dtype=np.float64).reshape(-1, 2),
            features_z=np.array([x.z_range for x in f], dtype=np.float64).reshape(-1, 2),
            features_rcs_m2=np.array([x.rcs_m2 for x in f], dtype=np.float64),
            features_radius_m=np.array([x.radius_m for x in f], dtype=np.float64),
            path=np.asarray(path, dtype=np.float64),
            path_closed=closed,
            variant=variant,
            seed=seed,
            info=self.info,
        )


def along_walls(builder: SceneBuilder, space: FreeSpace, path: np.ndarray, count: int, make, clearance: float):
    """Place ``count`` objects against the walls: ``make(xy, yaw)`` gets a point just inside the wall."""
    rng = builder.rng
    walls = [w for w in space.boundaries(0.05) if len(w) >= 2]
    lengths = np.array([np.sum(np.hypot(*np.diff(w, axis=0).T)) for w in walls])
    if not walls or lengths.sum() <= 0:
        return
    placed, tries = 0, 0
    while placed < count and tries < 40 * count:
        tries += 1
        w = walls[int(rng.choice(len(walls), p=lengths / lengths.sum()))]
        i = int(rng.integers(0, len(w) - 1))
        a, b = w[i], w[i + 1]
        if math.hypot(*(b - a)) < 0.8:
            continue
        p = a + rng.uniform(0.2, 0.8) * (b - a)
        d = (b - a) / math.hypot(*(b - a))
        normal = np.array([-d[1], d[0]])
        if space.value_at(p + 0.3 * normal)[0] < 0:
            normal = -normal
        yaw = math.atan2(normal[1], normal[0])
        if make(p, normal, yaw, clearance, path):
            placed += 1
