"""Procedural 2.5-D scenes of the kinds ColoRadar covers, materials, and handheld trajectories.

A scene is a floor at z = 0, an optional flat ceiling, vertical wall segments with a height
interval, prisms (furniture, trunks, bushes: vertical sides plus horizontal top/bottom faces) and
point features (poles, legs, corners: strong radar scatterers). Kinds:

* ``hallway`` (ec_hallways): straight, L, T or ring corridors with doors, recesses, side rooms,
  pillars and clutter along the walls.
* ``lab`` (arpg_lab, aspen): a large room with shelving, workbenches, tables, chairs, equipment.
* ``classroom`` (edgar_classroom): a room with slightly rough walls and rows of desks and chairs.
* ``mine`` (edgar_army): curved tunnels with rough rock walls, side drifts, timber posts, rock piles.
* ``outdoor`` (outdoors, longboard): a path with trees (trunk + porous canopy), poles, bushes,
  grass, benches, cars, fences and building facades; ``creek`` variants are vegetation-heavy.

Free space of rooms, corridors and tunnels is a signed field (positive = free, union = max); its
zero contour (contourpy) becomes the walls, with a smooth random field added for rough rock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import contourpy
import numpy as np
from scipy import ndimage

from .raycast import SceneGeometry

SCENE_KINDS = ("hallway", "lab", "classroom", "mine", "outdoor")

# ColoRadar scene -> the simulated kind that resembles it.
COLORADAR_SCENE_KIND = {
    "ec_hallways": "hallway",
    "arpg_lab": "lab",
    "aspen": "lab",
    "edgar_classroom": "classroom",
    "edgar_army": "mine",
    "outdoors": "outdoor",
    "longboard": "outdoor",
}


@dataclass(frozen=True)
class Material:
    """Radar backscatter ``sigma0(theta) = diffuse cos^n(theta) + specular exp(-(theta / width)^2)``.

    ``mirror`` is the amplitude reflection coefficient used for multipath; LiDAR returns use
    ``lidar_reflectivity`` (0-1) and let rays through with ``lidar_porosity``.
    """

    name: str
    radar_diffuse: float
    radar_exponent: float
    radar_specular: float
    specular_width_deg: float
    mirror: float
    lidar_reflectivity: float
    lidar_porosity: float = 0.0
    radar_porosity: float = 0.0
    face_roughness_m: float = 0.0  # horizontal faces (tops, undersides) are this uneven


MATERIALS: tuple[Material, ...] = (
    Material("drywall", 0.10, 3.0, 0.4, 7.0, 0.35, 0.75),
    Material("concrete", 0.12, 2.5, 0.4, 8.0, 0.45, 0.55),
    Material("brick", 0.12, 2.2, 0.3, 10.0, 0.4, 0.45),
    Material("rock", 0.15, 1.5, 0.15, 18.0, 0.25, 0.35, face_roughness_m=0.1),
    Material("metal", 0.10, 3.0, 3.0, 5.0, 0.9, 0.6),
    Material("wood", 0.06, 2.5, 0.35, 9.0, 0.25, 0.6),
    Material("plastic", 0.03, 2.5, 0.2, 8.0, 0.15, 0.7),
    Material("fabric", 0.015, 1.5, 0.02, 15.0, 0.05, 0.5),
    Material(
        "foliage", 0.006, 1.0, 0.0, 20.0, 0.05, 0.35, lidar_porosity=0.45, radar_porosity=0.5, face_roughness_m=1.2
    ),
    Material("grass", 0.004, 1.0, 0.0, 20.0, 0.05, 0.3, lidar_porosity=0.35, radar_porosity=0.7, face_roughness_m=0.4),
    Material("bark", 0.08, 1.5, 0.25, 15.0, 0.2, 0.3),
    Material("fence", 0.05, 1.5, 0.5, 10.0, 0.3, 0.5, lidar_porosity=0.7, radar_porosity=0.3),
    Material("floor", 0.012, 3.0, 0.0, 5.0, 0.3, 0.5),
    Material("ceiling", 0.01, 3.0, 0.0, 5.0, 0.2, 0.7),
    Material("gravel", 0.03, 1.5, 0.0, 5.0, 0.15, 0.3),
    Material("lawn", 0.008, 1.5, 0.0, 5.0, 0.05, 0.25),
    Material("asphalt", 0.012, 2.5, 0.0, 5.0, 0.25, 0.15),
)
MATERIAL_INDEX = {m.name: i for i, m in enumerate(MATERIALS)}


def material_array(attribute: str) -> np.ndarray:
    return np.array([getattr(m, attribute) for m in MATERIALS], dtype=np.float64)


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


# Geometry helpers -----------------------------------------------------------------------------


def _convex_ccw(polygon: np.ndarray) -> np.ndarray:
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
        polygon = _convex_ccw(polygon)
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


def densify(polyline: np.ndarray, step_m: float, closed: bool = False) -> np.ndarray:
    pts = np.asarray(polyline, dtype=np.float64)
    if closed:
        pts = np.vstack([pts, pts[:1]])
    seg = np.hypot(*np.diff(pts, axis=0).T)
    s = np.concatenate([[0], np.cumsum(seg)])
    samples = np.arange(0, s[-1], step_m)
    out = np.stack([np.interp(samples, s, pts[:, 0]), np.interp(samples, s, pts[:, 1])], axis=1)
    return out if closed else np.vstack([out, pts[-1:]])


def _along_walls(builder: SceneBuilder, space: FreeSpace, path: np.ndarray, count: int, make, clearance: float):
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


# Generators ---------------------------------------------------------------------------------


def hallway_scene(rng: np.random.Generator, seed: int = 0) -> Scene:
    width = rng.uniform(1.8, 3.0)
    height = rng.uniform(2.6, 3.2)
    layout = str(rng.choice(["straight", "L", "T", "ring"], p=[0.25, 0.3, 0.2, 0.25]))
    corridors = []  # (centre, size)
    if layout == "straight":
        length = rng.uniform(35, 60)
        corridors.append(((length / 2, 0.0), (length, width)))
        path = np.array([[1.5, 0.0], [length - 1.5, 0.0]])
        closed = False
    elif layout in ("L", "T"):
        l1, l2 = rng.uniform(20, 35), rng.uniform(12, 25) * rng.choice([-1, 1])
        extra = rng.uniform(8, 15) if layout == "T" else 0.0
        corridors.append((((l1 + extra) / 2, 0.0), (l1 + extra + width / 2, width)))
        corridors.append(((l1, l2 / 2), (width, abs(l2) + width / 2)))
        path = np.array([[1.5, 0.0], [l1, 0.0], [l1, l2 - 1.5 * np.sign(l2)]])
        closed = False
    else:
        lx, ly = rng.uniform(18, 32), rng.uniform(10, 22)
        for cy in (0.0, ly):
            corridors.append(((lx / 2, cy), (lx + width, width)))
        for cx in (0.0, lx):
            corridors.append(((cx, ly / 2), (width, ly + width)))
        path = np.array([[0, 0], [lx, 0], [lx, ly], [0, ly]], dtype=np.float64)
        closed = True
    centers = np.array([c for c, _ in corridors])
    sizes = np.array([s for _, s in corridors])
    lo = (centers - sizes / 2).min(axis=0) - 8.0
    hi = (centers + sizes / 2).max(axis=0) + 8.0
    space = FreeSpace((lo[0], lo[1], hi[0], hi[1]), 0.05)
    for c, s in corridors:
        space.add_rectangle(c, s)

    builder = SceneBuilder("hallway", rng, height, "floor")
    dense_path = densify(path, 0.25, closed)
    # Doors (recesses), side rooms through open doors, half pillars.
    rooms = 0
    for c, s in corridors:
        horizontal = s[0] > s[1]
        length = max(s)
        along = np.arange(-length / 2 + 2.0, length / 2 - 2.0, rng.uniform(3.0, 6.0))
        for a in along:
            side = rng.choice([-1, 1])
            offset = side * (min(s) / 2)
            door_center = (c[0] + a, c[1] + offset) if horizontal else (c[0] + offset, c[1] + a)
            normal = (0.0, side) if horizontal else (side, 0.0)
            r = rng.random()
            if r < 0.55:
                depth = rng.uniform(0.08, 0.2)
                dc = (door_center[0] + normal[0] * depth / 2, door_center[1] + normal[1] * depth / 2)
                size = (0.95, depth + 0.02) if horizontal else (depth + 0.02, 0.95)
                space.add_rectangle(dc, size)
                for e in (-0.475, 0.475):
                    xy = (door_center[0] + e, door_center[1]) if horizontal else (door_center[0], door_center[1] + e)
                    builder.feature(xy, 0.0, 2.1, 0.4, 0.03)
            elif r < 0.68 and rooms < 4:
                rooms += 1
                rw, rd = rng.uniform(3, 6), rng.uniform(3, 5)
                dc = (door_center[0] + normal[0] * 0.15, door_center[1] + normal[1] * 0.15)
                space.add_rectangle(dc, (1.0, 0.4) if horizontal else (0.4, 1.0))
                room_c = (door_center[0] + normal[0] * (0.3 + rd / 2), door_center[1] + normal[1] * (0.3 + rd / 2))
                space.add_rectangle(room_c, (rw, rd) if horizontal else (rd, rw))
                for _ in range(int(rng.integers(1, 4))):
                    jitter = (
                        rng.uniform(-0.3, 0.3, 2) * [rw, rd] if horizontal else rng.uniform(-0.3, 0.3, 2) * [rd, rw]
                    )
                    p = (room_c[0] + jitter[0], room_c[1] + jitter[1])
                    if builder.clear_of(p, 0.8, dense_path, 1.0):
                        builder.box(
                            p, rng.uniform(0.5, 1.6, 2), 0.0, rng.uniform(0.5, 1.9), str(rng.choice(["wood", "metal"]))
                        )
            elif r < 0.78:
                pillar = (door_center[0] - normal[0] * 0.1, door_center[1] - normal[1] * 0.1)
                space.subtract_rectangle(
                    pillar, (rng.uniform(0.3, 0.6), 0.4) if horizontal else (0.4, rng.uniform(0.3, 0.6))
                )
    builder.walls_from(
        space, 0.0, height, str(rng.choice(["drywall", "concrete", "brick"], p=[0.5, 0.35, 0.15])), 0.02, True
    )
    builder.corner_features(space, concave_rcs=2.5, convex_rcs=0.4, z1=height)

    def clutter(p, normal, yaw, clearance, path):
        kind = rng.choice(["bin", "bench", "fountain", "radiator", "cabinet", "board"])
        if kind == "bin":
            r = rng.uniform(0.18, 0.3)
            c = p + normal * (r + 0.05)
            if not builder.clear_of(c, r, path, clearance):
                return False
            metal = rng.random() < 0.4
            builder.cylinder(
                c, r, 0.0, rng.uniform(0.5, 1.0), "metal" if metal else "plastic", rcs=0.6 if metal else 0.1
            )
        elif kind in ("bench", "radiator", "cabinet", "board"):
            dims = {
                "bench": (1.5, 0.45, 0.0, 0.45, "wood"),
                "radiator": (1.0, 0.12, 0.1, 0.7, "metal"),
                "cabinet": (0.9, 0.45, 0.0, 1.9, "metal"),
                "board": (1.2, 0.06, 0.9, 1.8, "wood"),
            }[kind]
            w, d, z0, z1, mat = dims
            c = p + normal * (d / 2 + 0.02)
            if not builder.clear_of(c, w / 2, path, clearance):
                return False
            builder.box(c, (d, w), z0, z1, mat, yaw)
        else:
            c = p + normal * 0.2
            if not builder.clear_of(c, 0.3, path, clearance):
                return False
            builder.box(c, (0.35, 0.45), 0.0, 1.0, "metal", yaw)
        return True

    _along_walls(builder, space, dense_path, int(rng.integers(4, 14)), clutter, clearance=0.45)
    builder.ceiling_fixtures(space, rng.uniform(2.0, 3.5), 0.3)
    builder.info = {"layout": layout, "width_m": round(float(width), 2), "height_m": round(float(height), 2)}
    return builder.build(path, closed, variant=layout, seed=seed)


def _room_scene(rng: np.random.Generator, kind: str, seed: int) -> Scene:
    classroom = kind == "classroom"
    w = rng.uniform(8, 12) if classroom else rng.uniform(9, 16)
    d = rng.uniform(6.5, 10) if classroom else rng.uniform(7, 12)
    height = rng.uniform(2.6, 3.2) if classroom else rng.uniform(2.8, 4.5)
    space = FreeSpace((-w / 2 - 6, -d / 2 - 6, w / 2 + 6, d / 2 + 6), 0.05)
    space.add_rectangle((0, 0), (w, d))
    # An entrance corridor or alcove on one side.
    side = rng.choice([-1, 1])
    if rng.random() < 0.6:
        space.add_rectangle((rng.uniform(-w / 4, w / 4), side * (d / 2 + 1.5)), (rng.uniform(1.5, 2.5), 3.0))
    for _ in range(int(rng.integers(0, 3))):
        space.subtract_rectangle(
            (rng.uniform(-w / 2, w / 2), rng.choice([-1, 1]) * d / 2), (rng.uniform(0.3, 0.8), rng.uniform(0.3, 0.8))
        )
    inset = rng.uniform(1.5, 2.1)
    loop = np.array(
        [
            [-w / 2 + inset, -d / 2 + inset],
            [w / 2 - inset, -d / 2 + inset],
            [w / 2 - inset, d / 2 - inset],
            [-w / 2 + inset, d / 2 - inset],
        ]
    )
    if classroom:
        space.roughen(rng.uniform(0.02, 0.06), 0.6, rng)
        material = str(rng.choice(["rock", "concrete"], p=[0.6, 0.4]))
        floor = "gravel" if material == "rock" else "floor"
    else:
        material = str(rng.choice(["drywall", "concrete", "brick"]))
        floor = "floor"
    builder = SceneBuilder(kind, rng, height, floor)
    builder.walls_from(space, 0.0, height, material, 0.02 if not classroom else 0.03, not classroom)
    builder.corner_features(space, concave_rcs=3.0, convex_rcs=0.4, z1=height)
    dense_path = densify(loop, 0.25, True)

    # Central furniture inside the loop.
    inner_w, inner_d = w - 2 * inset - 1.4, d - 2 * inset - 1.4
    if classroom:
        rows = max(1, int(inner_d // 1.3))
        cols = max(1, int(inner_w // 1.6))
        for i in range(rows):
            for j in range(cols):
                cx = -inner_w / 2 + (j + 0.5) * inner_w / cols
                cy = -inner_d / 2 + (i + 0.5) * inner_d / rows
                if rng.random() < 0.85:
                    builder.table((cx, cy), (rng.uniform(1.1, 1.5), 0.55), 0.0, rng.uniform(0.72, 0.76))
                    if rng.random() < 0.8:
                        builder.chair((cx + rng.uniform(-0.3, 0.3), cy - 0.55), math.pi / 2 + rng.uniform(-0.3, 0.3))
    else:
        count = int(rng.integers(2, 7))
        for _ in range(40):
            if count == 0 or inner_w < 1.0 or inner_d < 1.0:
                break
            c = (rng.uniform(-inner_w / 2, inner_w / 2), rng.uniform(-inner_d / 2, inner_d / 2))
            if not builder.clear_of(c, 1.0, dense_path, 0.7):
                continue
            r = rng.random()
            if r < 0.55:
                builder.table(
                    c, (rng.uniform(1.2, 2.0), rng.uniform(0.7, 0.9)), rng.uniform(0, np.pi), rng.uniform(0.72, 0.92)
                )
                for _ in range(int(rng.integers(0, 3))):
                    builder.chair(
                        (c[0] + rng.uniform(-0.8, 0.8), c[1] + rng.uniform(-0.8, 0.8)), rng.uniform(0, 2 * np.pi)
                    )
            elif r < 0.8:
                builder.box(
                    c,
                    rng.uniform(0.4, 1.2, 2),
                    0.0,
                    rng.uniform(0.3, 1.2),
                    str(rng.choice(["wood", "metal", "plastic"])),
                    rng.uniform(0, np.pi),
                )
            else:
                builder.box(
                    c,
                    (rng.uniform(0.5, 0.8), rng.uniform(0.4, 0.6)),
                    0.15,
                    rng.uniform(0.5, 0.9),
                    "metal",
                    rng.uniform(0, np.pi),
                )
                builder.feature(c, 0.0, 0.15, 0.3, 0.05)
            count -= 1

    def along(p, normal, yaw, clearance, path):
        r = rng.random()
        if r < (0.2 if classroom else 0.4):
            depth, length, top, mat = rng.uniform(0.4, 0.6), rng.uniform(0.9, 2.0), rng.uniform(1.8, 2.3), "metal"
        elif r < 0.75:
            depth, length, top, mat = rng.uniform(0.6, 0.8), rng.uniform(1.2, 2.4), rng.uniform(0.85, 0.95), "wood"
        else:
            depth, length, top, mat = (
                rng.uniform(0.4, 0.9),
                rng.uniform(0.4, 1.0),
                rng.uniform(0.4, 1.3),
                str(rng.choice(["plastic", "metal", "fabric"])),
            )
        c = p + normal * (depth / 2 + 0.03)
        if not builder.clear_of(c, length / 2, path, clearance):
            return False
        builder.box(c, (depth, length), 0.0, top, mat, yaw)
        if mat == "metal":
            builder.feature(c + normal * depth / 2, 0.0, top, 0.5, 0.05)
        return True

    _along_walls(builder, space, dense_path, int(rng.integers(4, 12)), along, clearance=0.5)
    builder.ceiling_fixtures(space, rng.uniform(1.8, 3.0), 0.3)
    builder.info = {"width_m": round(float(w), 2), "depth_m": round(float(d), 2), "height_m": round(float(height), 2)}
    return builder.build(loop, True, variant="classroom" if classroom else "lab", seed=seed)


def lab_scene(rng: np.random.Generator, seed: int = 0) -> Scene:
    return _room_scene(rng, "lab", seed)


def classroom_scene(rng: np.random.Generator, seed: int = 0) -> Scene:
    return _room_scene(rng, "classroom", seed)


def _random_curve(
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


def mine_scene(rng: np.random.Generator, seed: int = 0) -> Scene:
    length = rng.uniform(50, 80)
    main = _random_curve(rng, length, 0.25, rng.uniform(0.03, 0.08))
    half = rng.uniform(1.5, 2.3) + 0.35 * ndimage.gaussian_filter1d(rng.standard_normal(len(main)), 20) * 4
    half = np.clip(half, 1.3, 2.8)
    tubes = [(main, half)]
    for _ in range(int(rng.integers(0, 3))):
        i = int(rng.integers(len(main) // 5, 4 * len(main) // 5))
        d = main[min(i + 1, len(main) - 1)] - main[max(i - 1, 0)]
        heading = math.atan2(d[1], d[0]) + rng.choice([-1, 1]) * rng.uniform(0.6, 1.4)
        branch = _random_curve(rng, rng.uniform(8, 20), 0.25, 0.05, main[i], heading)
        tubes.append((branch, np.clip(rng.uniform(1.2, 1.9) + 0.1 * rng.standard_normal(len(branch)), 1.1, 2.2)))
    for _ in range(int(rng.integers(0, 4))):  # alcoves
        i = int(rng.integers(5, len(main) - 5))
        d = main[i + 1] - main[i - 1]
        normal = np.array([-d[1], d[0]]) / np.hypot(*d)
        centre = main[i] + rng.choice([-1, 1]) * normal * (half[i] + 0.6)
        tubes.append((np.array([main[i], centre]), np.array([1.0, 1.0])))
    allpts = np.vstack([t[0] for t in tubes])
    lo, hi = allpts.min(axis=0) - 5, allpts.max(axis=0) + 5
    space = FreeSpace((lo[0], lo[1], hi[0], hi[1]), 0.1)
    for pts, hw in tubes:
        space.add_tube(
            densify(pts, 0.1) if len(pts) == 2 else pts, hw if len(pts) > 2 else np.full(len(densify(pts, 0.1)), hw[0])
        )
    space.roughen(rng.uniform(0.08, 0.18), rng.uniform(0.8, 1.5), rng)
    space.roughen(rng.uniform(0.03, 0.08), 0.25, rng)
    height = rng.uniform(2.4, 3.4)
    builder = SceneBuilder("mine", rng, height, "gravel", "rock")
    builder.walls_from(space, 0.0, height, "rock", 0.04, False)
    path = main[::4][2:-2]
    dense_path = densify(path, 0.25)

    def post(p, normal, yaw, clearance, path_):
        r = rng.random()
        if r < 0.45:
            c = p + normal * 0.12
            if not builder.clear_of(c, 0.15, path_, clearance):
                return False
            builder.box(c, (0.2, 0.2), 0.0, height, "wood", yaw)
            builder.feature(c, 0.0, height, 0.5, 0.1)
        elif r < 0.8:
            c = p + normal * rng.uniform(0.3, 0.6)
            radius = rng.uniform(0.3, 0.8)
            if not builder.clear_of(c, radius, path_, clearance):
                return False
            builder.prism(regular_polygon(c, radius, 7, rng, 0.3), 0.0, rng.uniform(0.2, 0.8), "rock")
        else:
            c = p + normal * 0.5
            if not builder.clear_of(c, 0.8, path_, clearance):
                return False
            builder.box(c, (rng.uniform(0.6, 1.0), rng.uniform(1.0, 2.0)), 0.2, rng.uniform(0.8, 1.6), "metal", yaw)
            builder.feature(c, 0.0, 0.2, 0.8, 0.1)
        return True

    _along_walls(builder, space, dense_path, int(length / rng.uniform(3, 6)), post, clearance=0.6)
    builder.ceiling_fixtures(space, rng.uniform(1.5, 3.0), 0.2)
    builder.info = {
        "length_m": round(float(length), 1),
        "height_m": round(float(height), 2),
        "branches": len(tubes) - 1,
    }
    return builder.build(path, False, variant="tunnel", seed=seed)


def outdoor_scene(rng: np.random.Generator, seed: int = 0, variant: str | None = None) -> Scene:
    variant = variant or str(rng.choice(["campus", "creek"]))
    creek = variant == "creek"
    length = rng.uniform(60, 100)
    path = _random_curve(rng, length, 0.5, rng.uniform(0.01, 0.04))
    builder = SceneBuilder("outdoor", rng, None, "lawn" if creek else str(rng.choice(["asphalt", "lawn", "gravel"])))
    dense_path = densify(path, 0.25)
    tangent = np.gradient(path, axis=0)
    tangent /= np.maximum(np.hypot(*tangent.T), 1e-9)[:, None]
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    half_clear = rng.uniform(1.2, 2.0)

    def spot(offset_lo, offset_hi):
        i = int(rng.integers(0, len(path)))
        side = rng.choice([-1, 1])
        return path[i] + side * rng.uniform(offset_lo, offset_hi) * normal[i], i, side

    def tree(c, r_trunk):
        builder.cylinder(
            c, r_trunk, 0.0, rng.uniform(2.0, 3.5), "bark", sides=8, rcs=rng.uniform(0.5, 2.0) * r_trunk / 0.2
        )
        crown = _convex_ccw(regular_polygon(c, rng.uniform(1.5, 3.2), 10, rng, 0.2))
        z0 = rng.uniform(2.0, 3.5)
        z1 = z0 + rng.uniform(3, 6)
        builder.slab_polygons.append(crown)
        builder.slab_z.append((z0, z1))
        builder.slab_material.append(MATERIAL_INDEX["foliage"])
        builder.wall(crown, z0, z1, "foliage", closed=True)

    if not creek:
        # Building facades along one or both sides.
        for side in ([-1], [1], [-1, 1])[int(rng.integers(3))]:
            offset = rng.uniform(5, 11)
            facade = path[::10] + side * offset * normal[::10]
            facade = facade + ndimage.gaussian_filter1d(rng.standard_normal((len(facade), 2)), 1, axis=0) * 0.05
            builder.wall(facade, 0.0, rng.uniform(6, 15), str(rng.choice(["concrete", "brick"])), mirror=True)
            for p in facade[1:-1:2]:
                builder.feature(p, 0.0, 6.0, 1.5, 0.05)
        placements = {
            "pole": rng.integers(3, 8),
            "tree": rng.integers(4, 12),
            "bush": rng.integers(4, 14),
            "bench": rng.integers(1, 5),
            "car": rng.integers(0, 4),
            "bin": rng.integers(1, 5),
            "fence": rng.integers(0, 3),
            "grass": rng.integers(2, 8),
        }
    else:
        placements = {
            "pole": rng.integers(0, 3),
            "tree": rng.integers(10, 25),
            "bush": rng.integers(20, 45),
            "bench": rng.integers(0, 3),
            "car": 0,
            "bin": rng.integers(0, 2),
            "fence": rng.integers(1, 4),
            "grass": rng.integers(10, 30),
            "rock": rng.integers(2, 8),
        }
    for kind, count in placements.items():
        placed, tries = 0, 0
        while placed < int(count) and tries < 60:
            tries += 1
            if kind == "pole":
                c, _, _ = spot(half_clear + 0.3, half_clear + 2.5)
                if builder.clear_of(c, 0.15, dense_path, half_clear):
                    builder.cylinder(
                        c,
                        rng.uniform(0.06, 0.12),
                        0.0,
                        rng.uniform(3.0, 6.0),
                        "metal",
                        sides=6,
                        rcs=rng.uniform(1.0, 3.0),
                    )
                    placed += 1
            elif kind == "tree":
                c, _, _ = spot(half_clear + 0.5, half_clear + 9.0)
                r = rng.uniform(0.1, 0.35)
                if builder.clear_of(c, r + 0.2, dense_path, half_clear):
                    tree(c, r)
                    placed += 1
            elif kind in ("bush", "grass"):
                c, _, _ = spot(half_clear + 0.2, half_clear + 8.0)
                radius = rng.uniform(0.4, 1.5) if kind == "bush" else rng.uniform(0.5, 2.0)
                if builder.clear_of(c, radius, dense_path, half_clear - 0.3):
                    top = rng.uniform(0.5, 1.8) if kind == "bush" else rng.uniform(0.15, 0.5)
                    builder.prism(
                        regular_polygon(c, radius, 8, rng, 0.35), 0.0, top, "foliage" if kind == "bush" else "grass"
                    )
                    placed += 1
            elif kind == "rock":
                c, _, _ = spot(half_clear + 0.3, half_clear + 6.0)
                radius = rng.uniform(0.3, 0.9)
                if builder.clear_of(c, radius, dense_path, half_clear):
                    builder.prism(regular_polygon(c, radius, 7, rng, 0.3), 0.0, rng.uniform(0.3, 1.0), "rock")
                    placed += 1
            elif kind == "bench":
                c, i, side = spot(half_clear + 0.4, half_clear + 1.5)
                yaw = math.atan2(tangent[i, 1], tangent[i, 0])
                if builder.clear_of(c, 0.9, dense_path, half_clear):
                    builder.table(c, (1.6, 0.5), yaw, 0.45, "wood", "metal")
                    placed += 1
            elif kind == "car":
                c, i, side = spot(half_clear + 1.5, half_clear + 4.0)
                yaw = math.atan2(tangent[i, 1], tangent[i, 0])
                if builder.clear_of(c, 2.3, dense_path, half_clear):
                    builder.box(c, (4.4, 1.8), 0.25, 1.5, "metal", yaw)
                    for e in (-1.4, 1.4):
                        builder.feature((c[0] + e * math.cos(yaw), c[1] + e * math.sin(yaw)), 0.0, 0.25, 1.5, 0.3)
                    placed += 1
            elif kind == "bin":
                c, _, _ = spot(half_clear + 0.2, half_clear + 1.0)
                if builder.clear_of(c, 0.35, dense_path, half_clear):
                    builder.cylinder(c, 0.3, 0.0, 1.0, "metal", rcs=0.8)
                    placed += 1
            elif kind == "fence":
                i = int(rng.integers(0, max(1, len(path) - 30)))
                j = min(len(path), i + int(rng.integers(8, 30)))
                side = rng.choice([-1, 1])
                run = path[i:j] + side * (half_clear + rng.uniform(0.5, 3.0)) * normal[i:j]
                if len(run) >= 2:
                    builder.wall(run, 0.0, rng.uniform(0.9, 1.8), "fence")
                    for p in run[::4]:
                        builder.feature(p, 0.0, 1.2, 0.3, 0.03)
                    placed += 1
    builder.info = {"length_m": round(float(length), 1)}
    return builder.build(path, False, variant=variant, seed=seed)


GENERATORS = {
    "hallway": hallway_scene,
    "lab": lab_scene,
    "classroom": classroom_scene,
    "mine": mine_scene,
    "outdoor": outdoor_scene,
}


def make_scene(kind: str, seed: int) -> Scene:
    """A random scene of ``kind`` (one of :data:`SCENE_KINDS`), reproducible from ``seed``."""
    if kind not in GENERATORS:
        raise ValueError(f"unknown scene kind {kind!r}; choose from {', '.join(SCENE_KINDS)}")
    return GENERATORS[kind](np.random.default_rng(seed), seed=seed)


# Trajectories -------------------------------------------------------------------------------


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
