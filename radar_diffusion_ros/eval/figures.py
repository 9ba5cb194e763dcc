"""PNG figures: polar and bird's-eye views of RAHs, BEV images and point clouds (matplotlib, Agg)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..grid import PolarGrid


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def polar_panel(ax, image: np.ndarray, grid: PolarGrid, title: str, cmap: str = "viridis", vmin=None, vmax=None):
    """Image in its own coordinates: range (m) up, azimuth (deg) across with the radar's left on the left."""
    extent = (np.rad2deg(grid.azimuth_max_rad), np.rad2deg(grid.azimuth_min_rad), 0.0, grid.max_range_m)
    handle = ax.imshow(
        np.asarray(image)[:, ::-1], origin="lower", aspect="auto", extent=extent, cmap=cmap, vmin=vmin, vmax=vmax
    )
    ax.set_xlabel("azimuth (deg, + = left)")
    ax.set_ylabel("range (m)")
    ax.set_title(title)
    return handle


def bev_panel(ax, grid: PolarGrid, title: str, image: np.ndarray | None = None, clouds=(), cmap: str = "magma"):
    """Bird's-eye view with x forward (up) and y left (left): an image and/or point clouds.

    ``clouds`` is a sequence of ``(points (N, >=2), label, colour, size)``.
    """
    if image is not None:
        raster, extent = grid.to_cartesian(image, resolution_m=grid.max_range_m / 400)
        ax.imshow(raster, extent=extent, cmap=cmap, interpolation="nearest")
    for points, label, colour, size in clouds:
        points = np.asarray(points, dtype=np.float64).reshape(len(points), -1) if len(points) else np.zeros((0, 2))
        ax.scatter(points[:, 1], points[:, 0], s=size, c=colour, label=f"{label} ({len(points)})", linewidths=0)
    r = grid.max_range_m
    ax.set_xlim(r, -r)
    ax.set_ylim(min(0.0, r * float(np.cos(grid.azimuth_max_rad))), r)
    ax.set_aspect("equal")
    ax.set_xlabel("y (m, left)")
    ax.set_ylabel("x (m, forward)")
    ax.set_title(title)
    if clouds:
        ax.legend(loc="lower left", fontsize=7, markerscale=3)


def save_rah_figure(
    path: str | Path, rah: np.ndarray, grid: PolarGrid, cfar_points: np.ndarray | None = None, title: str = ""
) -> Path:
    """RAH in polar coordinates and as a bird's-eye view, with optional OS-CFAR points."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.2))
    handle = polar_panel(axes[0], rah, grid, "RAH (polar)", vmin=0, vmax=1)
    fig.colorbar(handle, ax=axes[0], fraction=0.046)
    clouds = [] if cfar_points is None else [(cfar_points, "OS-CFAR", "cyan", 6)]
    bev_panel(axes[1], grid, "RAH (bird's-eye)", image=rah, clouds=clouds, cmap="viridis")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def save_prediction_figure(
    path: str | Path,
    grid: PolarGrid,
    rah: np.ndarray,
    bev: np.ndarray | None,
    dense_points: np.ndarray,
    reference_points: np.ndarray | None = None,
    cfar_points: np.ndarray | None = None,
    title: str = "",
) -> Path:
    """RAH | predicted BEV | dense points against the reference (LiDAR) points."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(17, 5.4))
    polar_panel(axes[0], rah, grid, "RAH (model input)", vmin=0, vmax=1)
    if bev is not None:
        polar_panel(axes[1], bev, grid, "predicted BEV", cmap="magma", vmin=0, vmax=1)
    else:
        axes[1].axis("off")
    clouds = []
    if reference_points is not None:
        clouds.append((reference_points, "LiDAR", "0.6", 3))
    if cfar_points is not None:
        clouds.append((cfar_points, "OS-CFAR", "tab:blue", 8))
    clouds.append((dense_points, "dense radar", "tab:red", 4))
    bev_panel(axes[2], grid, "points (radar frame)", clouds=clouds)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
