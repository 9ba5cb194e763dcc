"""Choose the BEV point threshold of an exported model by the paper's F-score on training frames.

Tuning uses the training split (never the test split the model is evaluated on). Ground truth is
the frame's stored LiDAR points, or the BEV target's pixel centres when a dataset stores none.
The mean of K samples (``num_samples = K``) is smoother than one sample, so it gets its own
threshold, tuned the same way.
"""

from __future__ import annotations

import numpy as np

from ..data.dataset import DatasetSplit
from ..metrics import frame_metrics
from .runner import load_runner

CANDIDATES = tuple(round(float(t), 3) for t in np.arange(0.10, 0.71, 0.05))


def tune_threshold(
    model_path,
    dataset_root,
    frames: int = 200,
    num_steps: int | None = None,
    seed: int = 0,
    threads: int = 2,
    candidates=CANDIDATES,
    num_samples: int = 1,
    providers=("CPUExecutionProvider",),
) -> dict:
    """``{"threshold", "f_score", "chamfer_m", "frames", "num_samples", "table"}`` for the best mean F-score."""
    runner = load_runner(model_path, threads=threads, seed=seed, providers=providers)
    data = DatasetSplit(dataset_root, "train")
    grid = runner.metadata.grid
    picks = np.unique(np.linspace(0, len(data) - 1, min(frames, len(data))).astype(int))
    steps = num_steps or runner.metadata.default_steps
    scores = {t: [] for t in candidates}
    chamfers = {t: [] for t in candidates}
    for index in picks:
        rah = data.rah_history(int(index), runner.metadata.history_frames)
        probability = runner.predict(rah, num_steps=steps, num_samples=num_samples).probability
        truth = data.lidar(int(index))
        if len(truth) == 0:
            truth = grid.image_to_points(np.asarray(data.bev[int(index)], np.float32), 0.5)
        for t in candidates:
            m = frame_metrics(grid.image_to_points(probability, t), truth)
            scores[t].append(m.f_score)
            chamfers[t].append(m.chamfer_m)
    table = [
        {
            "threshold": t,
            "f_score": float(np.nanmean(scores[t])),
            "chamfer_m": float(np.nanmean(chamfers[t])) if np.isfinite(chamfers[t]).any() else float("nan"),
        }
        for t in candidates
    ]
    best = max(table, key=lambda row: (np.nan_to_num(row["f_score"], nan=-1.0), -row["threshold"]))
    return {**best, "frames": int(len(picks)), "num_steps": steps, "num_samples": num_samples, "table": table}
