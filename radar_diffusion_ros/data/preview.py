"""PNG preview of a prepared dataset: random rows as RAH | BEV target | LiDAR points."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .frames import PrepareError


def save_preview(root: str | Path, path: str | Path | None = None, samples: int = 6, seed: int = 0) -> Path:
    """PNG of random samples: RAH | BEV target | LiDAR points (bird's-eye), one row each."""
    from ..plotting import bev_panel, polar_panel, pyplot, save_png
    from .dataset import DatasetSplit

    root = Path(root)
    rows = []
    rng = np.random.default_rng(seed)
    for split_name in ("train", "test"):
        try:
            split = DatasetSplit(root, split_name)
        except Exception:  # noqa: BLE001 - a missing split simply has no rows
            continue
        if len(split):
            picks = rng.choice(len(split), size=min(len(split), max(1, samples // 2)), replace=False)
            rows += [(split_name, split, int(i)) for i in sorted(picks)]
    if not rows:
        raise PrepareError(f"{root}: no frames to preview")
    plt = pyplot()
    fig, axes = plt.subplots(len(rows), 3, figsize=(14, 4.2 * len(rows)), squeeze=False)
    for ax_row, (split_name, split, index) in zip(axes, rows):
        grid = split.meta.grid
        sequence = split.meta.sequences[int(split.sequence[index])]
        label = f"{split_name} {sequence.id} frame {int(split.frame[index])}"
        polar_panel(ax_row[0], np.asarray(split.rah[index], dtype=np.float32), grid, f"RAH - {label}", vmin=0, vmax=1)
        polar_panel(
            ax_row[1], np.asarray(split.bev[index], dtype=np.float32), grid, "BEV target", cmap="gray", vmin=0, vmax=1
        )
        bev_panel(ax_row[2], grid, "LiDAR points (radar frame)", clouds=[(split.lidar(index), "LiDAR", "tab:red", 1)])
    fig.tight_layout()
    return save_png(fig, Path(path) if path else root / "preview.png", dpi=80)
