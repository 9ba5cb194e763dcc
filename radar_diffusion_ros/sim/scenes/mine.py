"""``mine`` (edgar_army): curved tunnels with rough rock walls, side drifts, timber posts, rock piles."""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from .builder import Scene, SceneBuilder, along_walls
from .shapes import FreeSpace, densify, random_curve, regular_polygon


def mine_scene(rng: np.random.Generator, seed: int = 0) -> Scene:
    length = rng.uniform(50, 80)
    main = random_curve(rng, length, 0.25, rng.uniform(0.03, 0.08))
    half = rng.uniform(1.5, 2.3) + 0.35 * ndimage.gaussian_filter1d(rng.standard_normal(len(main)), 20) * 4
    half = np.clip(half, 1.3, 2.8)
    tubes = [(main, half)]
    for _ in range(int(rng.integers(0, 3))):
        i = int(rng.integers(len(main) // 5, 4 * len(main) // 5))
        d = main[min(i + 1, len(main) - 1)] - main[max(i - 1, 0)]
        heading = math.atan2(d[1], d[0]) + rng.choice([-1, 1]) * rng.uniform(0.6, 1.4)
        branch = random_curve(rng, rng.uniform(8, 20), 0.25, 0.05, main[i], heading)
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

    along_walls(builder, space, dense_path, int(length / rng.uniform(3, 6)), post, clearance=0.6)
    builder.ceiling_fixtures(space, rng.uniform(1.5, 3.0), 0.2)
    builder.info = {
        "length_m": round(float(length), 1),
        "height_m": round(float(height), 2),
        "branches": len(tubes) - 1,
    }
    return builder.build(path, False, variant="tunnel", seed=seed)
