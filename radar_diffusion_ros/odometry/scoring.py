"""Trajectories scored against ground truth with evo, and TUM trajectory files.

The ground truth (base in world) is interpolated at the estimate's stamps and expressed in the
odometry frame (the base at the first estimated stamp). Planar odometry is scored in the plane:
both trajectories projected onto x-y (evo's ``Plane.XY``: height dropped, yaw kept) for the ATE after
an SE(2) Umeyama alignment and for the RPE over 1 m of travelled ground-truth path (all pairs) and
over one frame (consecutive pairs), translation and rotation; the ATE after an SE(3) alignment of
the unprojected trajectories is also given. evo is imported here only (not by the node).
"""

from __future__ import annotations

import copy
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..geometry import RigidTransform, interpolate_pose
from .registration import DIVERGED, FAILED

RPE_DELTA_M = 1.0


class ScoringError(ValueError):
    pass


@dataclass
class GroundTruth:
    """Poses of the base in the world: stamps (s), positions (N, 3), quaternions (N, 4, x y z w)."""

    stamps_s: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray

    def __post_init__(self) -> None:
        order = np.argsort(np.asarray(self.stamps_s, dtype=np.float64), kind="stable")
        self.stamps_s = np.asarray(self.stamps_s, dtype=np.float64)[order]
        self.positions = np.asarray(self.positions, dtype=np.float64).reshape(-1, 3)[order]
        self.quaternions = np.asarray(self.quaternions, dtype=np.float64).reshape(-1, 4)[order]

    def __len__(self) -> int:
        return int(self.stamps_s.size)

    def covers(self, stamp_s: float) -> bool:
        return len(self) >= 2 and self.stamps_s[0] <= stamp_s <= self.stamps_s[-1]

    def pose(self, stamp_s: float) -> RigidTransform:
        return interpolate_pose(self.stamps_s, self.positions, self.quaternions, stamp_s)


@dataclass
class TrajectoryScore:
    frames: int
    scored_frames: int
    path_m: float  # ground-truth path length over the scored frames
    ate_se2_m: float
    ate_se3_m: float
    rpe_trans_m_per_m: float
    rpe_rot_deg_per_m: float
    rpe_trans_m_per_frame: float
    rpe_rot_deg_per_frame: float
    failed_share: float
    diverged_share: float

    def to_dict(self) -> dict:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in asdict(self).items()}


def evo_trajectory(stamps_s, poses):
    from evo.core.trajectory import PoseTrajectory3D

    return PoseTrajectory3D(poses_se3=[np.asarray(p, dtype=np.float64) for p in poses], timestamps=np.asarray(stamps_s))


def reference_poses(ground_truth: GroundTruth, stamps_s: np.ndarray, origin_s: float) -> list[np.ndarray]:
    """Ground truth at ``stamps_s`` in the odometry frame: relative to the base at ``origin_s``."""
    origin = ground_truth.pose(origin_s).inverse()
    return [(origin @ ground_truth.pose(float(t))).as_matrix() for t in stamps_s]


def _statistic(metric, data) -> float:
    from evo.core import metrics
    from evo.core.filters import FilterException

    try:
        metric.process_data(data)
    except (FilterException, metrics.MetricsException):
        return math.nan  # e.g. a path shorter than the RPE's 1 m
    return float(metric.get_statistic(metrics.StatisticsType.rmse))


def _aligned(est, ref):
    """``est`` after evo's Umeyama alignment to ``ref``; unaligned (both start at the odometry origin) when
    the estimate does not move enough to align (e.g. every registration failed, or it stayed at one point)."""
    from evo.core.geometry import GeometryException

    aligned = copy.deepcopy(est)
    try:
        aligned.align(ref)
    except GeometryException:
        return copy.deepcopy(est)
    return aligned


def score_trajectory(stamps_s, poses, statuses, ground_truth: GroundTruth, origin_s: float | None = None):
    """Scores of one estimated trajectory (base in the odometry frame) against the ground truth."""
    from evo.core import metrics
    from evo.core.metrics import PoseRelation, Unit
    from evo.core.trajectory import Plane

    stamps_s = np.asarray(stamps_s, dtype=np.float64)
    statuses = list(statuses)
    if not len(stamps_s):
        raise ScoringError("no estimated poses")
    keep = np.array([ground_truth.covers(float(t)) for t in stamps_s])
    if keep.sum() < 2:
        raise ScoringError("the ground truth covers fewer than two estimated poses")
    origin_s = float(stamps_s[keep][0] if origin_s is None else origin_s)
    kept = [p for p, k in zip(poses, keep) if k]
    est = evo_trajectory(stamps_s[keep], kept)
    ref = evo_trajectory(stamps_s[keep], reference_poses(ground_truth, stamps_s[keep], origin_s))
    ate_se3 = _statistic(metrics.APE(PoseRelation.translation_part), (ref, _aligned(est, ref)))
    est.project(Plane.XY)
    ref.project(Plane.XY)
    aligned2 = _aligned(est, ref)
    ate_se2 = _statistic(metrics.APE(PoseRelation.translation_part), (ref, aligned2))

    def rpe(relation, delta, unit, all_pairs):
        metric = metrics.RPE(relation, delta, unit, 0.1, all_pairs=all_pairs, pairs_from_reference=True)
        return _statistic(metric, (ref, est))

    n = len(statuses)
    return TrajectoryScore(
        frames=n,
        scored_frames=int(keep.sum()),
        path_m=float(ref.path_length),
        ate_se2_m=ate_se2,
        ate_se3_m=ate_se3,
        rpe_trans_m_per_m=rpe(PoseRelation.translation_part, RPE_DELTA_M, Unit.meters, True),
        rpe_rot_deg_per_m=rpe(PoseRelation.rotation_angle_deg, RPE_DELTA_M, Unit.meters, True),
        rpe_trans_m_per_frame=rpe(PoseRelation.translation_part, 1, Unit.frames, False),
        rpe_rot_deg_per_frame=rpe(PoseRelation.rotation_angle_deg, 1, Unit.frames, False),
        failed_share=sum(s == FAILED for s in statuses) / n,
        diverged_share=sum(s == DIVERGED for s in statuses) / n,
    )


def write_tum(path: str | Path, stamps_s, poses) -> Path:
    """``timestamp x y z qx qy qz qw`` per line, written by evo."""
    from evo.tools import file_interface

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    file_interface.write_tum_trajectory_file(str(path), evo_trajectory(stamps_s, poses))
    return path
