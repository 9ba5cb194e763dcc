"""Run discovery under a dataset root and the paper's train/test split."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from .messages import RecordingError

RUN_NAME = re.compile(r"^(?:(?P<date>\d{1,2}_\d{1,2}_\d{4})_)?(?P<scene>[A-Za-z][A-Za-z0-9_]*?)_run(?P<run>\d+)$")
PAPER_TRAIN_RUNS = 3
PAPER_EXCLUDED = {("longboard", 5)}


@dataclass(frozen=True)
class RunInfo:
    name: str
    scene: str
    run: int
    path: Path


def parse_run_name(name: str) -> tuple[str, int] | None:
    stem = name
    for suffix in (".bag", ".mcap", ".db3"):
        if stem.endswith(suffix):
            stem = stem[: -len(suffix)]
    match = RUN_NAME.match(stem)
    if not match:
        return None
    return match.group("scene"), int(match.group("run"))


def find_runs(root: str | Path) -> list[RunInfo]:
    """Runs under a ColoRadar (or simulator) root: export folders, ``.bag`` files, ROS 2 bag folders."""
    root = Path(root)
    if not root.is_dir():
        raise RecordingError(f"{root}: not a folder")
    try:
        entries = sorted(root.iterdir())
    except OSError as exc:
        raise RecordingError(f"{root}: cannot list the folder ({exc.strerror})") from None
    runs = []
    for entry in entries:
        parsed = parse_run_name(entry.name)
        if parsed is None:
            continue
        if entry.is_dir() or entry.suffix in (".bag", ".mcap", ".db3"):
            name = entry.name if entry.is_dir() else entry.stem
            runs.append(RunInfo(name, parsed[0], parsed[1], entry))
    return runs


def paper_split(runs: list[RunInfo]) -> dict[str, str]:
    """The paper's split: the first three runs of each scene train, the rest test; longboard run 5 excluded."""
    split = {}
    by_scene: dict[str, list[RunInfo]] = {}
    for run in runs:
        by_scene.setdefault(run.scene, []).append(run)
    for scene, scene_runs in by_scene.items():
        ordered = sorted(scene_runs, key=lambda r: r.run)
        for i, run in enumerate(ordered):
            if (scene, run.run) in PAPER_EXCLUDED:
                split[run.name] = "excluded"
            else:
                split[run.name] = "train" if i < PAPER_TRAIN_RUNS else "test"
    return split
