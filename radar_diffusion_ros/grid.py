"""The polar image grid shared by the RAH, the model's BEV output and the LiDAR BEV target.

Convention (used everywhere in the package): an image is ``[range, azimuth]``; row ``i`` is the
range ``(i + 0.5) * range_resolution_m`` from the radar, ascending; column ``j`` is the azimuth
``azimuth_min_rad + (j + 0.5) * azimuth_resolution_rad``, ascending counter-clockwise (towards +y,
the radar's left, REP-103). Values describe pixel centres; pixel ``(i, j)`` covers
``[i, i + 1) * dr`` by ``azimuth_min + [j, j + 1) * da``. Points are in the radar frame, z = 0.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np


class GridError(ValueError):
    """A polar grid definition that cannot describe an image."""


@dataclass(frozen=True)
class PolarGrid:
    num_range_bins: int = 128
    num_azimuth_bins: int = 128
    max_range_m: float = 16.0
    azimuth_min_rad: float = -math.pi / 2
    azimuth_max_rad: float = math.pi / 2

    def __post_init__(self) -> None:
        for name in ("num_range_bins", "num_azimuth_bins"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or not 1 <= value <= 4096:
                raise GridError(f"{name} must be an integer in [1, 4096], got {value!r}")
        if not (math.isfinite(self.max_range_m) and self.max_range_m > 0):
            raise GridError(f"max_range_m must be a positive number, got {self.max_range_m!r}")
        if not (-math.pi <= self.azimuth_min_rad < self.azimuth_max_rad <= math.pi):
            raise GridError(
                "need -pi <= azimuth_min_rad < azimuth_max_rad <= pi, got "
                f"{self.azimuth_min_rad!r}, {self.azimuth_max_rad!r}"
            )

    @property
    def shape(self) -> tuple[int, int]:
        return (self.num_range_bins, self.num_azimuth_bins)

    @property
    def range_resolution_m(self) -> float:
        return self.max_range_m / self.num_range_bins

    @property
    def azimuth_resolution_rad(self) -> float:
        return (self.azimuth_max_rad - self.azimuth_min_rad) / self.num_azimuth_bins

    def range_centers_m(self) -> np.ndarray:
        return (np.arange(self.num_range_bins) + 0.5) * self.range_resolution_m

    def azimuth_centers_rad(self) -> np.ndarray:
        return self.azimuth_min_rad + (np.arange(self.num_azimuth_bins) + 0.5) * self.azimuth_resolution_rad

    def polar_to_pixels(
        self, range_m: np.ndarray, azimuth_rad: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Row and column indices of polar coordinates, and the mask of those inside the grid."""
        range_m = np.asarray(range_m, dtype=np.float64)
        azimuth_rad = np.asarray(azimuth_rad, dtype=np.float64)
        rows = np.floor(range_m / self.range_resolution_m)
        cols = np.floor((azimuth_rad - self.azimuth_min_rad) / self.azimuth_resolution_rad)
        inside = (
            np.isfinite(rows)
            & np.isfinite(cols)
            & (rows >= 0)
            & (rows < self.num_range_bins)
            & (cols >= 0)
            & (cols < self.num_azimuth_bins)
        )
        rows = np.where(inside, rows, 0).astype(np.int64)
        cols = np.where(inside, cols, 0).astype(np.int64)
        return rows, cols, inside

    def xy_to_pixels(self, x_m: np.ndarray, y_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x_m = np.asarray(x_m, dtype=np.float64)
        y_m = np.asarray(y_m, dtype=np.float64)
        return self.polar_to_pixels(np.hypot(x_m, y_m), np.arctan2(y_m, x_m))

    def rasterize_xy(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """Binary float32 image with 1 wherever at least one point falls in the pixel."""
        rows, cols, inside = self.xy_to_pixels(x_m, y_m)
        image = np.zeros(self.shape, dtype=np.float32)
        image[rows[inside], cols[inside]] = 1.0
        return image

    def target_points(self, bev: np.ndarray) -> np.ndarray:
        """``(N, 2)`` x, y of the occupied cells (> 0.5) of a binary BEV target: the ground truth the
        training, the threshold tuning and the evaluation compare predictions with."""
        return self.image_to_points(np.asarray(bev, dtype=np.float32), 0.5)[:, :2]

    def image_to_points(self, image: np.ndarray, threshold: float) -> np.ndarray:
        """Pixels whose value exceeds ``threshold`` as an ``(N, 4)`` float32 array x, y, z, value.

        Points sit at pixel centres with z = 0, ordered row-major (range, then azimuth).
        """
        image = np.asarray(image)
        return self.mask_to_points(image > threshold, image)

    def mask_to_points(self, mask: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Pixels where ``mask`` is true as ``(N, 4)`` x, y, z = 0, ``values`` at those pixels."""
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != self.shape or np.shape(values) != self.shape:
            raise GridError(f"image shape {mask.shape} / {np.shape(values)} does not match the grid {self.shape}")
        rows, cols = np.nonzero(mask)
        return self.points_at(rows + 0.5, cols + 0.5, np.asarray(values)[rows, cols])

    def points_at(self, row_coords: np.ndarray, col_coords: np.ndarray, values: np.ndarray) -> np.ndarray:
        """``(N, 4)`` x, y, z = 0, ``values`` at fractional pixel coordinates (``i + 0.5`` = a pixel's centre)."""
        r = np.asarray(row_coords) * self.range_resolution_m
        a = self.azimuth_min_rad + np.asarray(col_coords) * self.azimuth_resolution_rad
        points = np.empty((r.size, 4), dtype=np.float32)
        points[:, 0] = r * np.cos(a)
        points[:, 1] = r * np.sin(a)
        points[:, 2] = 0.0
        points[:, 3] = values
        return points

    def to_cartesian(
        self, image: np.ndarray, resolution_m: float = 0.05
    ) -> tuple[np.ndarray, tuple[float, float, float, float]]:
        """Nearest-pixel resampling of a polar image onto a bird's-eye raster for display.

        The raster's rows run along x (forward) from far to near and its columns along y from the
        radar's left (+y) to its right, so it shows as seen from above with x up. Cells outside the
        field of view are NaN. Returns the raster and its imshow extent
        ``(left, right, bottom, top) = (y_max, y_min, x_min, x_max)``.
        """
        r_max = self.max_range_m
        x_min = min(0.0, r_max * float(np.cos(np.linspace(self.azimuth_min_rad, self.azimuth_max_rad, 361)).min()))
        xs = np.arange(r_max, x_min, -resolution_m) - resolution_m / 2
        ys = np.arange(r_max, -r_max, -resolution_m) - resolution_m / 2
        yy, xx = np.meshgrid(ys, xs)
        rows, cols, inside = self.xy_to_pixels(xx, yy)
        raster = np.full(xx.shape, np.nan, dtype=np.float32)
        raster[inside] = np.asarray(image, dtype=np.float32)[rows[inside], cols[inside]]
        extent = (r_max, float(ys[-1] - resolution_m / 2), float(xs[-1] - resolution_m / 2), r_max)
        return raster, extent

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, values: dict) -> PolarGrid:
        known = {f: values[f] for f in cls.__dataclass_fields__ if f in values}
        missing = set(cls.__dataclass_fields__) - set(known)
        if missing:
            raise GridError(f"grid description lacks {sorted(missing)}")
        return cls(
            num_range_bins=int(known["num_range_bins"]),
            num_azimuth_bins=int(known["num_azimuth_bins"]),
            max_range_m=float(known["max_range_m"]),
            azimuth_min_rad=float(known["azimuth_min_rad"]),
            azimuth_max_rad=float(known["azimuth_max_rad"]),
        )

    def matches(self, other: PolarGrid, tolerance: float = 1e-6) -> bool:
        return (
            self.shape == other.shape
            and abs(self.max_range_m - other.max_range_m) <= tolerance
            and abs(self.azimuth_min_rad - other.azimuth_min_rad) <= tolerance
            and abs(self.azimuth_max_rad - other.azimuth_max_rad) <= tolerance
        )
