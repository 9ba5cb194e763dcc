"""The paper's 2-D point-cloud metrics (metres, per frame): Chamfer, Hausdorff, F-score.

* Chamfer = mean over GT of the distance to the nearest prediction + mean over predictions of
  the distance to the nearest GT point (the sum of both directed means, as in the paper).
* Hausdorff = max of both directed maxima.
* F-score at ``d`` (0.1 m): precision = share of predicted points within d of a GT point, recall =
  share of GT points within d of a prediction, F = 2PR / (P + R) (0 when P + R = 0).

Empty clouds: distances to an empty set are undefined, so a frame with an empty prediction or an
empty ground truth gets NaN Chamfer and Hausdorff and is reported in ``empty_prediction`` /
``empty_ground_truth``; its F-score is 0 (nothing correct was predicted, or nothing could be
recalled) unless both are empty (F = NaN). :func:`summarize` averages over the frames where a
metric is defined and always reports how many frames were empty, so they are never dropped
silently.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial import cKDTree

F_SCORE_THRESHOLD_M = 0.1


@dataclass(frozen=True)
class FrameMetrics:
    chamfer_m: float
    hausdorff_m: float
    f_score: float
    precision: float
    recall: float
    num_predicted: int
    num_ground_truth: int

    @property
    def empty_prediction(self) -> bool:
        return self.num_predicted == 0

    @property
    def empty_ground_truth(self) -> bool:
        return self.num_ground_truth == 0

    def to_dict(self) -> dict:
        return asdict(self)


def _xy(points: np.ndarray) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] < 2:
        if points.size == 0:
            return np.zeros((0, 2))
        raise ValueError(f"points must be (N, >=2), got shape {points.shape}")
    return points[:, :2]


def frame_metrics(predicted: np.ndarray, ground_truth: np.ndarray, threshold_m: float = F_SCORE_THRESHOLD_M) -> FrameMetrics:
    """Metrics of one frame; only x and y of each point are used."""
    pred, gt = _xy(predicted), _xy(ground_truth)
    n_pred, n_gt = len(pred), len(gt)
    if n_pred == 0 or n_gt == 0:
        f = math.nan if n_pred == 0 and n_gt == 0 else 0.0
        precision = math.nan if n_pred == 0 else 0.0
        recall = math.nan if n_gt == 0 else 0.0
        return FrameMetrics(math.nan, math.nan, f, precision, recall, n_pred, n_gt)
    gt_to_pred, _ = cKDTree(pred).query(gt, k=1)
    pred_to_gt, _ = cKDTree(gt).query(pred, k=1)
    chamfer = float(gt_to_pred.mean() + pred_to_gt.mean())
    hausdorff = float(max(gt_to_pred.max(), pred_to_gt.max()))
    precision = float(np.mean(pred_to_gt <= threshold_m))
    recall = float(np.mean(gt_to_pred <= threshold_m))
    f = 2 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0
    return FrameMetrics(chamfer, hausdorff, float(f), precision, recall, n_pred, n_gt)


@dataclass(frozen=True)
class MetricsSummary:
    num_frames: int
    chamfer_m: float
    hausdorff_m: float
    f_score: float
    empty_prediction: int
    empty_ground_truth: int
    mean_predicted_points: float

    def to_dict(self) -> dict:
        return asdict(self)


def summarize(frames: list[FrameMetrics]) -> MetricsSummary:
    """Average over frames (NaN-aware), with the counts of empty frames."""
    if not frames:
        return MetricsSummary(0, math.nan, math.nan, math.nan, 0, 0, math.nan)

    def mean(values: list[float]) -> float:
        array = np.asarray(values, dtype=np.float64)
        array = array[np.isfinite(array)]
        return float(array.mean()) if array.size else math.nan

    return MetricsSummary(
        num_frames=len(frames),
        chamfer_m=mean([f.chamfer_m for f in frames]),
        hausdorff_m=mean([f.hausdorff_m for f in frames]),
        f_score=mean([f.f_score for f in frames]),
        empty_prediction=sum(f.empty_prediction for f in frames),
        empty_ground_truth=sum(f.empty_ground_truth for f in frames),
        mean_predicted_points=float(np.mean([f.num_predicted for f in frames])),
    )
