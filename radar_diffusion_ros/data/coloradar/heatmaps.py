"""ColoRadar's own heatmaps in a run folder: read and written.

Layout (ColoRadar's export, as ARPG's coloradar-library reads it)::

    single_chip/heatmaps/data/heatmap_<i>.bin   float32 [elevation][azimuth][range] x (intensity, doppler)
    single_chip/heatmaps/timestamps.txt         seconds, one per line (heatmap i on line i)

with the binning in ``<root>/calib/single_chip/heatmap_cfg.txt``
(:class:`~radar_diffusion_ros.radar.coloradar_heatmap.HeatmapConfig`). A file whose size is not
the configuration's heatmap size, a missing configuration or a missing listed file raises
:class:`HeatmapError` naming the file.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ...radar.coloradar_heatmap import HEATMAP_CFG, HeatmapConfig, HeatmapError
from .messages import RecordingError, format_stamp, read_timestamps

HEATMAP_DIR = Path("single_chip") / "heatmaps"


def heatmap_config_for_run(run_dir: str | Path) -> HeatmapConfig:
    """``heatmap_cfg.txt`` of a run: ``<run>/../calib/single_chip/``, else ``<run>/calib/single_chip/``."""
    run_dir = Path(run_dir)
    candidates = [
        run_dir.parent / "calib" / "single_chip" / HEATMAP_CFG,
        run_dir / "calib" / "single_chip" / HEATMAP_CFG,
    ]
    for path in candidates:
        if path.is_file():
            return HeatmapConfig.from_file(path)
    raise HeatmapError(f"{run_dir}: no heatmap configuration ({candidates[0]} not found)")


def read_heatmap(path: str | Path, config: HeatmapConfig) -> np.ndarray:
    """One heatmap file -> ``(elevation, azimuth, range, 2)`` float32 (intensity, doppler)."""
    path = Path(path)
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise HeatmapError(f"{path}: heatmap file not found") from None
    if size != config.num_bytes:
        e, a, r, _ = config.shape
        raise HeatmapError(
            f"{path}: {size} bytes, but {config.source} gives {e} elevation x {a} azimuth x {r} range x 2 float32 "
            f"= {config.num_bytes} bytes"
        )
    return np.fromfile(path, dtype="<f4").astype(np.float32, copy=False).reshape(config.shape)


class HeatmapReader:
    """The heatmaps of one export run folder, in timestamp order."""

    def __init__(self, run_dir: str | Path, config: HeatmapConfig | None = None):
        self.run_dir = Path(run_dir)
        self.dir = self.run_dir / HEATMAP_DIR
        if not (self.dir / "data").is_dir():
            raise HeatmapError(f"{self.dir / 'data'}: missing (the run carries no ColoRadar heatmaps)")
        self.config = config or heatmap_config_for_run(self.run_dir)
        try:
            self.stamps_ns = read_timestamps(self.dir / "timestamps.txt")
        except RecordingError as exc:
            raise HeatmapError(str(exc)) from None

    def __len__(self) -> int:
        return len(self.stamps_ns)

    def path(self, index: int) -> Path:
        return self.dir / "data" / f"heatmap_{index}.bin"

    def heatmap(self, index: int) -> np.ndarray:
        return read_heatmap(self.path(index), self.config)

    def __iter__(self) -> Iterator[tuple[int, np.ndarray]]:
        for i, stamp in enumerate(self.stamps_ns):
            yield stamp, self.heatmap(i)


class HeatmapWriter:
    """Heatmaps into ``<run>/single_chip/heatmaps/`` (timestamps written on close)."""

    def __init__(self, run_dir: str | Path, config: HeatmapConfig):
        self.dir = Path(run_dir) / HEATMAP_DIR
        (self.dir / "data").mkdir(parents=True, exist_ok=True)
        self.config = config
        self.stamps_ns: list[int] = []

    def write(self, stamp_ns: int, heatmap: np.ndarray) -> Path:
        heatmap = np.asarray(heatmap)
        if heatmap.shape != self.config.shape:
            raise HeatmapError(f"heatmap has shape {heatmap.shape}, {self.config.source} gives {self.config.shape}")
        path = self.dir / "data" / f"heatmap_{len(self.stamps_ns)}.bin"
        np.ascontiguousarray(heatmap, dtype="<f4").tofile(path)
        self.stamps_ns.append(int(stamp_ns))
        return path

    def close(self) -> None:
        (self.dir / "timestamps.txt").write_text("".join(format_stamp(s) + "\n" for s in self.stamps_ns))

    def __enter__(self) -> HeatmapWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
