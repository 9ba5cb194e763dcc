"""``corner``: an L-shaped corner on one side of the path: a wall along the path that ends at a
building corner and turns away (``ends``), or one that begins there (``begins``); open on the
other side."""

from __future__ import annotations

import numpy as np

from .builder import Scene, SceneBuilder
from .one_sided import choose_side, extended, offset_curve, path_frame, side_name, straight_path


def corner_scene(rng: np.random.Generator, seed: int = 0) -> Scene:
    side = choose_side(rng)
    variant = str(rng.choice(["ends", "begins"]))
    length = rng.uniform(30, 50)
    path = straight_path(rng, length, rng.uniform(0.0, 0.015))
    offset = rng.uniform(1.3, 3.5)
    depth = rng.uniform(4.0, 12.0)
    height = rng.uniform(2.5, 10.0)
    material = str(rng.choice(["concrete", "brick", "drywall"]))
    builder = SceneBuilder("corner", rng, None, str(rng.choice(["asphalt", "floor", "gravel"])))
    long_path = extended(path, 8.0)
    along = offset_curve(long_path, side * offset)
    k = int(rng.uniform(0.35, 0.65) * len(along))
    _, normal = path_frame(long_path)
    vertex = along[k]
    away = vertex + side * depth * normal[k]
    leg = along[: k + 1] if variant == "ends" else along[k:]
    builder.wall(
        leg[::-2][::-1] if variant == "ends" else leg[::2], 0.0, height, material, mirror=True
    )  # keeps the vertex
    builder.wall(np.array([vertex, away]), 0.0, height, material, mirror=True)
    builder.feature(vertex, 0.0, height, float(rng.uniform(0.4, 1.5)), 0.05)  # convex edge
    for p in leg[4:-4:8]:
        builder.feature(p, 0.0, min(height, 3.0), float(rng.uniform(0.2, 1.0)), 0.05)
    builder.info = {
        "side": side_name(side),
        "structure_side": side_name(side),
        "offset_m": round(float(offset), 2),
        "corner_depth_m": round(float(depth), 2),
    }
    return builder.build(path, False, variant=f"{side_name(side)}_{variant}", seed=seed)
