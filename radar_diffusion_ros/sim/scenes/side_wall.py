"""``side_wall``: a long wall (facade, fence, retaining wall) on one side of the path, open space on
the other; pillars, downpipes and doorways along it, a few objects against it."""

from __future__ import annotations

import numpy as np

from .builder import Scene, SceneBuilder
from .one_sided import choose_side, extended, offset_curve, path_frame, side_name, straight_path


def side_wall_scene(rng: np.random.Generator, seed: int = 0) -> Scene:
    side = choose_side(rng)
    length = rng.uniform(40, 70)
    path = straight_path(rng, length, rng.uniform(0.0, 0.02))
    offset = rng.uniform(1.3, 4.0)
    height = rng.uniform(2.5, 12.0)
    material = str(rng.choice(["concrete", "brick", "drywall", "metal", "fence"], p=[0.35, 0.3, 0.15, 0.1, 0.1]))
    builder = SceneBuilder("side_wall", rng, None, str(rng.choice(["asphalt", "floor", "gravel"])))
    wall = offset_curve(extended(path, 8.0), side * offset)[::2]
    builder.wall(wall, 0.0, height, material, mirror=material != "fence")
    spacing = int(rng.integers(4, 12))
    for p in wall[1:-1:spacing]:
        builder.feature(p, 0.0, min(height, 3.0), float(rng.uniform(0.3, 2.0)), 0.05)
    inward = -side * path_frame(wall)[1]  # from the wall towards the path
    for _ in range(int(rng.integers(0, 6))):
        i = int(rng.integers(0, len(wall)))
        n = inward[i]
        depth = rng.uniform(0.3, 0.8)
        c = wall[i] + n * (depth / 2 + 0.05)
        if builder.clear_of(c, 0.6, path, 0.8):
            yaw = float(np.arctan2(n[1], n[0]))
            builder.box(c, (depth, rng.uniform(0.5, 1.5)), 0.0, rng.uniform(0.5, 1.5), "metal", yaw)
    builder.info = {"side": side_name(side), "structure_side": side_name(side), "offset_m": round(float(offset), 2)}
    return builder.build(path, False, variant=side_name(side), seed=seed)
