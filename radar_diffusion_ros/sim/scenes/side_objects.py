"""``side_objects``: an open path (plaza, parking lot, park) with objects on one side only: parked
cars, poles, bins, benches, bushes, boxes and trees."""

from __future__ import annotations

import math

import numpy as np

from .builder import Scene, SceneBuilder
from .materials import MATERIAL_INDEX
from .one_sided import choose_side, path_frame, side_name, straight_path
from .shapes import convex_ccw, densify, regular_polygon

OBJECTS = ("car", "pole", "bin", "bench", "bush", "box", "tree")


def side_objects_scene(rng: np.random.Generator, seed: int = 0) -> Scene:
    side = choose_side(rng)
    length = rng.uniform(35, 60)
    path = straight_path(rng, length, rng.uniform(0.0, 0.03))
    tangent, normal = path_frame(path)
    dense_path = densify(path, 0.25)
    clearance = rng.uniform(1.0, 1.6)
    builder = SceneBuilder("side_objects", rng, None, str(rng.choice(["asphalt", "lawn", "gravel"])))
    target = int(rng.integers(12, 30))
    placed, tries = 0, 0
    while placed < target and tries < 40 * target:
        tries += 1
        kind = str(rng.choice(OBJECTS, p=[0.2, 0.15, 0.15, 0.1, 0.15, 0.15, 0.1]))
        i = int(rng.integers(0, len(path)))
        lateral = side * rng.uniform(clearance + 0.3, clearance + 9.0)
        c = path[i] + lateral * normal[i]
        yaw = math.atan2(tangent[i, 1], tangent[i, 0])
        radius = {"car": 2.3, "pole": 0.15, "bin": 0.35, "bench": 0.9, "bush": 1.2, "box": 0.8, "tree": 0.6}[kind]
        if not builder.clear_of(c, radius, dense_path, clearance):
            continue
        if kind == "car":
            builder.box(c, (4.4, 1.8), 0.25, 1.5, "metal", yaw)
            for e in (-1.4, 1.4):
                builder.feature((c[0] + e * math.cos(yaw), c[1] + e * math.sin(yaw)), 0.0, 0.25, 1.5, 0.3)
        elif kind == "pole":
            builder.cylinder(c, rng.uniform(0.06, 0.12), 0.0, rng.uniform(3.0, 6.0), "metal", 6, rng.uniform(1.0, 3.0))
        elif kind == "bin":
            builder.cylinder(c, 0.3, 0.0, 1.0, str(rng.choice(["metal", "plastic"])), rcs=0.6)
        elif kind == "bench":
            builder.table(c, (1.6, 0.5), yaw, 0.45, "wood", "metal")
        elif kind == "bush":
            builder.prism(
                regular_polygon(c, rng.uniform(0.4, 1.2), 8, rng, 0.35), 0.0, rng.uniform(0.5, 1.8), "foliage"
            )
        elif kind == "box":
            size = rng.uniform(0.5, 1.6, 2)
            builder.box(c, size, 0.0, rng.uniform(0.5, 2.0), str(rng.choice(["wood", "metal", "plastic"])), yaw)
        else:
            builder.cylinder(c, rng.uniform(0.12, 0.3), 0.0, rng.uniform(2.0, 3.5), "bark", 8, rng.uniform(0.5, 2.0))
            crown = convex_ccw(regular_polygon(c, rng.uniform(1.2, 2.5), 10, rng, 0.2))
            z0 = rng.uniform(2.0, 3.5)
            builder.slab_polygons.append(crown)
            builder.slab_z.append((z0, z0 + rng.uniform(2.5, 5.0)))
            builder.slab_material.append(MATERIAL_INDEX["foliage"])
            builder.wall(crown, z0, builder.slab_z[-1][1], "foliage", closed=True)
        placed += 1
    builder.info = {"side": side_name(side), "structure_side": side_name(side), "objects": placed}
    return builder.build(path, False, variant=side_name(side), seed=seed)
