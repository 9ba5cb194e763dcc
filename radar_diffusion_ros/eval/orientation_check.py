"""Which array mounting fits a recording: radar images of both mountings against the LiDAR.

For each paired radar/LiDAR frame the RAH and the OS-CFAR points are built twice, once for each
:class:`~radar_diffusion_ros.radar.orientation.ArrayOrientation`, and compared with the LiDAR BEV
target (after the rig's extrinsics): Chamfer distance of the OS-CFAR points to the target's occupied
pixels (lower fits better) and Pearson correlation of the RAH with the target image (higher fits
better). The two mountings are mirror images in azimuth, so on any scene that is not left/right
symmetric the right one wins both clearly; a symmetric scene gives no verdict rather than a guess.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..grid import PolarGrid
from ..metrics import frame_metrics
from ..radar.cfar import OSCFARDetector
from ..radar.config import RadarConfig
from ..radar.orientation import ArrayOrientation
from ..radar.rah import RAHBuilder, RAHParams

# A verdict needs both metrics to agree and this much margin: the losing mounting's mean Chamfer
# at least this factor above the winner's, and the winner ahead on correlation in most frames.
MIN_CHAMFER_RATIO = 1.1
MIN_FRAME_SHARE = 0.6


class OrientationCheckError(ValueError):
    """A recording that cannot be checked (no radar, no LiDAR, nothing paired)."""


def rah_bev_correlation(rah: np.ndarray, bev: np.ndarray) -> float:
    """Pearson correlation of an RAH with a BEV target on the same grid (NaN if either is flat)."""
    a = np.asarray(rah, dtype=np.float64).ravel()
    b = np.asarray(bev, dtype=np.float64).ravel()
    a = a - a.mean()
    b = b - b.mean()
    denominator = math.sqrt(float(a @ a) * float(b @ b))
    return float(a @ b) / denominator if denominator > 0 else math.nan


@dataclass
class MountingScores:
    """Per-frame scores of one mounting."""

    orientation: str
    chamfer_m: list[float] = field(default_factory=list)
    correlation: list[float] = field(default_factory=list)

    def mean_chamfer_m(self) -> float:
        values = [v for v in self.chamfer_m if math.isfinite(v)]
        return float(np.mean(values)) if values else math.nan

    def mean_correlation(self) -> float:
        values = [v for v in self.correlation if math.isfinite(v)]
        return float(np.mean(values)) if values else math.nan


@dataclass
class OrientationVerdict:
    configured: str
    frames: int
    scores: dict[str, MountingScores]
    best: str | None  # None: no clear verdict
    chamfer_ratio: float  # losing mean Chamfer / winning mean Chamfer (by Chamfer)
    correlation_margin: float  # winning mean correlation - losing (by correlation)
    chamfer_frame_share: float  # share of frames in which the Chamfer winner wins
    correlation_frame_share: float
    reason: str = ""
    heatmaps: dict | None = None  # comparison with the recording's own ColoRadar heatmaps

    @property
    def configured_fits(self) -> bool:
        return self.best == self.configured

    def to_dict(self) -> dict:
        return {
            "configured": self.configured,
            "best": self.best,
            "configured_fits": self.configured_fits,
            "frames": self.frames,
            "chamfer_ratio": self.chamfer_ratio,
            "correlation_margin": self.correlation_margin,
            "chamfer_frame_share": self.chamfer_frame_share,
            "correlation_frame_share": self.correlation_frame_share,
            "reason": self.reason,
            "mountings": {
                name: {
                    "mean_chamfer_m": s.mean_chamfer_m(),
                    "mean_correlation": s.mean_correlation(),
                    "chamfer_m": s.chamfer_m,
                    "correlation": s.correlation,
                }
                for name, s in self.scores.items()
            },
            "heatmaps": self.heatmaps,
        }


@dataclass
class FrameViews:
    """One frame seen both ways, for the figure."""

    bev: np.ndarray
    lidar_points: np.ndarray  # BEV-filtered LiDAR points in the radar frame
    rah: dict[str, np.ndarray]
    cfar_points: dict[str, np.ndarray]


class OrientationChecker:
    """Scores frames for both mountings of ``config`` (its own orientation is the configured one)."""

    def __init__(self, config: RadarConfig, grid: PolarGrid | None = None, rah_params: RAHParams | None = None):
        self.config = config
        self.grid = grid or PolarGrid()
        configured = config.orientation
        self.configured = configured.name
        self.builders = {
            o.name: RAHBuilder(config.with_orientation(o), self.grid, rah_params)
            for o in (configured, configured.mirrored)
        }
        self.detectors = {name: OSCFARDetector(b) for name, b in self.builders.items()}
        self.scores = {name: MountingScores(name) for name in self.builders}
        self.frames = 0

    def add_frame(self, cube: np.ndarray, bev: np.ndarray, lidar_points: np.ndarray | None = None) -> FrameViews:
        ground_truth = self.grid.image_to_points(bev, 0.5)
        views = FrameViews(bev, np.zeros((0, 3)) if lidar_points is None else lidar_points, {}, {})
        for name, builder in self.builders.items():
            rah = builder(cube)
            points = self.detectors[name].detect(cube)
            chamfer = frame_metrics(points, ground_truth).chamfer_m if len(ground_truth) else math.nan
            self.scores[name].chamfer_m.append(chamfer)
            self.scores[name].correlation.append(rah_bev_correlation(rah, bev))
            views.rah[name] = rah
            views.cfar_points[name] = points
        self.frames += 1
        return views

    def verdict(self) -> OrientationVerdict:
        a, b = self.scores[self.configured], self.scores[ArrayOrientation(self.configured).mirrored.name]
        cd_a, cd_b = a.mean_chamfer_m(), b.mean_chamfer_m()
        corr_a, corr_b = a.mean_correlation(), b.mean_correlation()
        by_chamfer = a if cd_a <= cd_b else b
        by_correlation = a if corr_a >= corr_b else b
        cd_win, cd_lose = sorted([cd_a, cd_b])
        chamfer_ratio = cd_lose / cd_win if cd_win > 0 else math.inf
        correlation_margin = abs(corr_a - corr_b)
        chamfer_share = _share(by_chamfer.chamfer_m, (b if by_chamfer is a else a).chamfer_m, lower=True)
        correlation_share = _share(by_correlation.correlation, (b if by_correlation is a else a).correlation)
        best, reason = None, ""
        if not all(math.isfinite(v) for v in (cd_a, cd_b, corr_a, corr_b)):
            reason = "no frame had both OS-CFAR detections and LiDAR targets"
        elif by_chamfer is not by_correlation:
            reason = (
                f"the metrics disagree (Chamfer favours {by_chamfer.orientation}, RAH correlation "
                f"{by_correlation.orientation}): the scene looks left/right symmetric"
            )
        elif chamfer_ratio < MIN_CHAMFER_RATIO or min(chamfer_share, correlation_share) < MIN_FRAME_SHARE:
            reason = (
                f"the margin is too small (Chamfer ratio {chamfer_ratio:.2f} < {MIN_CHAMFER_RATIO} or a frame share "
                f"under {MIN_FRAME_SHARE:.0%}): record a scene that is not left/right symmetric"
            )
        else:
            best = by_chamfer.orientation
        return OrientationVerdict(
            configured=self.configured,
            frames=self.frames,
            scores=self.scores,
            best=best,
            chamfer_ratio=chamfer_ratio,
            correlation_margin=correlation_margin,
            chamfer_frame_share=chamfer_share,
            correlation_frame_share=correlation_share,
            reason=reason,
        )


def _share(winner: list[float], loser: list[float], lower: bool = False) -> float:
    """Share of frames (where both are finite) in which ``winner`` beats ``loser``."""
    pairs = [(w, v) for w, v in zip(winner, loser) if math.isfinite(w) and math.isfinite(v)]
    if not pairs:
        return math.nan
    wins = sum((w < v) if lower else (w > v) for w, v in pairs)
    return wins / len(pairs)


class HeatmapComparison:
    """Which mounting's processing reproduces a recording's own ColoRadar heatmaps.

    ARPG's tools compute those heatmaps from the same ADC frames with their fixed convention, so this
    checks our reading of it (it is ``coloradar`` for ColoRadar's data), not the rig's mounting.
    """

    def __init__(self, config: RadarConfig, heatmap_config):
        self.config = config
        self.heatmap_config = heatmap_config
        configured = config.orientation
        self.orientations = (configured, configured.mirrored)
        self.correlations: dict[str, list[float]] = {o.name: [] for o in self.orientations}

    def add_frame(self, cube: np.ndarray, recorded: np.ndarray) -> None:
        from ..radar.coloradar_heatmap import cube_to_heatmap

        for o in self.orientations:
            ours = cube_to_heatmap(
                cube,
                self.config,
                self.heatmap_config,
                azimuth_sign=int(o.steering_sign),
                elevation_sign=int(o.elevation_steering_sign),
            )
            self.correlations[o.name].append(rah_bev_correlation(ours[..., 0], recorded[..., 0]))

    def summary(self) -> dict:
        means = {}
        for name, values in self.correlations.items():
            finite = [v for v in values if math.isfinite(v)]
            means[name] = float(np.mean(finite)) if finite else math.nan
        finite = {k: v for k, v in means.items() if math.isfinite(v)}
        best = max(finite, key=finite.get) if finite else None
        frames = len(next(iter(self.correlations.values())))
        return {"frames": frames, "mean_correlation": means, "best": best}


def save_orientation_figure(path, grid: PolarGrid, views: FrameViews, verdict: OrientationVerdict, title: str = ""):
    """One frame both ways: RAH with OS-CFAR and LiDAR points, bird's-eye, one column per mounting."""
    from ..plotting import bev_panel, pyplot, save_png

    plt = pyplot()
    names = list(views.rah)
    fig, axes = plt.subplots(1, len(names) + 1, figsize=(5.2 * (len(names) + 1), 3.9))
    lidar = views.lidar_points if len(views.lidar_points) else grid.image_to_points(views.bev, 0.5)
    bev_panel(axes[0], grid, "LiDAR BEV target", image=views.bev, cmap="gray_r")
    for ax, name in zip(axes[1:], names):
        scores = verdict.scores[name]
        label = "configured" if name == verdict.configured else "mirror"
        fit = " - fits" if verdict.best == name else ""
        bev_panel(
            ax,
            grid,
            f"{name} ({label}{fit})\nmean CD {scores.mean_chamfer_m():.2f} m, corr {scores.mean_correlation():.3f}",
            image=views.rah[name],
            clouds=[(lidar, "LiDAR", "white", 2), (views.cfar_points[name], "OS-CFAR", "red", 8)],
            cmap="viridis",
        )
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_png(fig, path, dpi=100)


__all__ = [
    "OrientationCheckError",
    "OrientationChecker",
    "OrientationVerdict",
    "HeatmapComparison",
    "rah_bev_correlation",
    "save_orientation_figure",
]
