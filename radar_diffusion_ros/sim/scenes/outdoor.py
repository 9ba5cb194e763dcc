"""``outdoor`` (outdoors, longboard): a path with trees (trunk + porous canopy), poles, bushes, grass,
benches, cars, fences and building facades; ``creek`` variants are vegetation-heavy."""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from .builder import Scene, SceneBuilder
from .materials import MATERIAL_INDEX
from .shapes import convex_ccw, densify, random_curve, regular_polygon


def outdoor_scene(rng: np.random.Generator, seed: int = 0, variant: str | None = None) -> Scene:
    variant = variant or str(rng.choice(["campus", "creek"]))
    creek = variant == "creek"
    length = rng.uniform(60, 100)
    path = random_curve(rng, length, 0.5, rng.uniform(0.01, 0.04))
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
        crown = convex_ccw(regular_polygon(c, rng.uniform(1.5, 3.2), 10, rng, 0.2))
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
