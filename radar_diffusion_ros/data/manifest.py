"""The simulator's manifest of a folder of recordings (``simulation.json``): sequences, seeds, splits, and what was written.

``prepare`` reads the split of each sequence from it. It records what the recordings hold, not the
plan: ``complete`` is false and the frame counts null until the run ends, and an interrupted run
records the radar frames each recording got (:func:`recorded_radar_frames`).
"""

from __future__ import annotations

import json
from pathlib import Path

MANIFEST = "simulation.json"


def write_manifest(out: Path, manifest: dict) -> None:
    """Replace ``simulation.json`` at once (a reader never sees half a file)."""
    temporary = out / (MANIFEST + ".tmp")
    temporary.write_text(json.dumps(manifest, indent=2))
    temporary.replace(out / MANIFEST)


def recorded_radar_frames(path: Path, fmt: str) -> int:
    """Radar frames a (possibly cut short) simulated recording holds."""
    if fmt == "export":
        return len(list((path / "single_chip" / "adc_samples" / "data").glob("frame_*.bin")))
    if not path.exists():
        return 0
    from .bags import BagError, BagSource
    from .rosmsgs import RADAR_CUBE_TOPIC

    try:
        with BagSource(path, warn=lambda message: None) as source:
            count = source.count(RADAR_CUBE_TOPIC)
            if count is None:  # salvaged: no index to count from
                count = sum(1 for _ in source.messages([RADAR_CUBE_TOPIC]))
            return int(count)
    except (BagError, OSError, ValueError):
        return 0
