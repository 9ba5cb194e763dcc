"""``side_openings``: a corridor whose wall on one side is broken by wide openings (doorways, an
atrium, a gallery) while the other side's wall is continuous."""

from __future__ import annotations

import numpy as np

from .builder import Scene, SceneBuilder
from .one_sided import choose_side, extended, offset_curve, side_name, straight_path
from .shapes import densify


def side_openings_scene(rng: np.random.Generator, seed: int = 0) -> Scene:
    side = choose_side(rng)  # the side with the openings
    length = rng.uniform(30, 55)
    path = straight_path(rng, length, rng.uniform(0.0, 0.01))
    half_width = rng.uniform(1.2, 2.0)
    height = rng.uniform(2.6, 3.5)
    material = str(rng.choice(["drywall", "concrete", "brick"], p=[0.5, 0.35, 0.15]))
    builder = SceneBuilder("side_openings", rng, height, "floor")
    long_path = densify(extended(path, 8.0), 0.25)
    closed_wall = offset_curve(long_path, -side * half_width)
    builder.wall(closed_wall[::4], 0.0, height, material, mirror=True)
    open_wall = offset_curve(long_path, side * half_width)
    i, pieces = 0, 0
    while i < len(open_wall) - 1:
        solid = int(rng.uniform(0.8, 2.5) / 0.25)
        gap = int(rng.uniform(3.0, 7.0) / 0.25)
        piece = open_wall[i : min(i + solid + 1, len(open_wall))]
        if len(piece) >= 2:
            builder.wall(piece[::4] if len(piece) > 8 else piece[[0, -1]], 0.0, height, material)
            for edge in (piece[0], piece[-1]):
                builder.feature(edge, 0.0, 2.1, 0.4, 0.03)  # door frames
            pieces += 1
        i += solid + gap
    builder.info = {
        "side": side_name(side),
        "openings_side": side_name(side),
        "structure_side": side_name(-side),
        "width_m": round(float(2 * half_width), 2),
        "wall_pieces": pieces,
    }
    return builder.build(path, False, variant=side_name(side), seed=seed)
