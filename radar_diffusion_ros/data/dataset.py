"""The cached (RAH, BEV) training dataset: on-disk format, writer and a fast torch Dataset.

Layout of a dataset directory::

    dataset.json                 format, grid, RAH/BEV parameters, sequences, provenance
    <split>/rah.npy              float16 [N, H, W], RAH in [0, 1]
    <split>/bev.npy              uint8   [N, H, W], binary LiDAR BEV target
    <split>/stamps.npy           float64 [N], radar frame stamps (s)
    <split>/sequence.npy         int32   [N], index into dataset.json "sequences"
    <split>/frame.npy            int32   [N], frame number within its sequence
    <split>/lidar_offsets.npy    int64   [N + 1], frame n's LiDAR points are rows offsets[n]:offsets[n+1]
    <split>/lidar_points.npy     float32 [M, 3], LiDAR points (BEV-filtered) in the radar frame

Frames of one sequence are stored contiguously and in time order, so a frame's RAH history is
the preceding rows of the same sequence. Arrays are memory-mapped when read.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..grid import PolarGrid

FORMAT = "radar_diffusion_ros.dataset/1"
SPLITS = ("train", "test")


class DatasetError(ValueError):
    """A dataset directory that is missing, incomplete or inconsistent."""


@dataclass
class SequenceInfo:
    id: str
    scene: str
    split: str
    num_frames: int = 0
    source: str = ""

    def to_dict(self) -> dict:
        return dict(id=self.id, scene=self.scene, split=self.split, num_frames=self.num_frames, source=self.source)


@dataclass
class DatasetMeta:
    grid: PolarGrid
    rah_params: dict = field(default_factory=dict)
    bev_params: dict = field(default_factory=dict)
    sequences: list[SequenceInfo] = field(default_factory=list)
    provenance: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {
            "format": FORMAT,
            "grid": self.grid.to_dict(),
            "rah_params": self.rah_params,
            "bev_params": self.bev_params,
            "sequences": [s.to_dict() for s in self.sequences],
            "provenance": self.provenance,
        }

    @classmethod
    def from_dict(cls, values: dict, source: str = "dataset.json") -> DatasetMeta:
        if values.get("format") != FORMAT:
            raise DatasetError(f"{source}: format {values.get('format')!r} is not {FORMAT!r}")
        try:
            return cls(
                grid=PolarGrid.from_dict(values["grid"]),
                rah_params=dict(values.get("rah_params", {})),
                bev_params=dict(values.get("bev_params", {})),
                sequences=[SequenceInfo(**s) for s in values.get("sequences", [])],
                provenance=dict(values.get("provenance", {})),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise DatasetError(f"{source}: malformed ({exc})") from None


def read_meta(root: str | Path) -> DatasetMeta:
    path = Path(root) / "dataset.json"
    try:
        values = json.loads(path.read_text())
    except FileNotFoundError:
        raise DatasetError(f"{path}: not found (is {root} a prepared dataset?)") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise DatasetError(f"{path}: unreadable ({exc})") from None
    return DatasetMeta.from_dict(values, str(path))


class DatasetWriter:
    """Streams frames into a dataset directory, one sequence at a time.

    >>> with DatasetWriter(root, meta) as writer:
    ...     writer.add(split, sequence_index, frame_index, stamp_s, rah, bev, lidar_xyz)
    """

    def __init__(self, root: str | Path, meta: DatasetMeta):
        self.root = Path(root)
        self.meta = meta
        self.root.mkdir(parents=True, exist_ok=True)
        self._buffers: dict[str, dict[str, list]] = {}

    def add(self, split: str, sequence: int, frame: int, stamp_s: float, rah: np.ndarray, bev: np.ndarray, lidar_xyz: np.ndarray) -> None:
        if split not in SPLITS:
            raise DatasetError(f"split must be one of {SPLITS}, got {split!r}")
        shape = self.meta.grid.shape
        if rah.shape != shape or bev.shape != shape:
            raise DatasetError(f"RAH {rah.shape} / BEV {bev.shape} do not match the grid {shape}")
        buf = self._buffers.setdefault(split, {k: [] for k in ("rah", "bev", "stamps", "sequence", "frame", "lidar")})
        buf["rah"].append(np.asarray(rah, dtype=np.float16))
        buf["bev"].append((np.asarray(bev) > 0.5).astype(np.uint8))
        buf["stamps"].append(float(stamp_s))
        buf["sequence"].append(int(sequence))
        buf["frame"].append(int(frame))
        buf["lidar"].append(np.asarray(lidar_xyz, dtype=np.float32).reshape(-1, 3))
        self.meta.sequences[sequence].num_frames += 1

    def close(self) -> None:
        for split, buf in self._buffers.items():
            order = np.lexsort((np.asarray(buf["frame"]), np.asarray(buf["sequence"])))
            directory = self.root / split
            directory.mkdir(parents=True, exist_ok=True)
            np.save(directory / "rah.npy", np.stack([buf["rah"][i] for i in order]))
            np.save(directory / "bev.npy", np.stack([buf["bev"][i] for i in order]))
            np.save(directory / "stamps.npy", np.asarray(buf["stamps"], dtype=np.float64)[order])
            np.save(directory / "sequence.npy", np.asarray(buf["sequence"], dtype=np.int32)[order])
            np.save(directory / "frame.npy", np.asarray(buf["frame"], dtype=np.int32)[order])
            lidar = [buf["lidar"][i] for i in order]
            offsets = np.zeros(len(lidar) + 1, dtype=np.int64)
            offsets[1:] = np.cumsum([len(p) for p in lidar])
            np.save(directory / "lidar_offsets.npy", offsets)
            np.save(directory / "lidar_points.npy", np.concatenate(lidar) if lidar else np.zeros((0, 3), np.float32))
        (self.root / "dataset.json").write_text(json.dumps(self.meta.to_dict(), indent=2))
        self._buffers.clear()

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, *exc) -> None:
        if exc[0] is None:
            self.close()


class DatasetSplit:
    """Memory-mapped arrays of one split, with per-frame access and RAH histories."""

    def __init__(self, root: str | Path, split: str):
        self.root = Path(root)
        self.meta = read_meta(root)
        self.split = split
        directory = self.root / split
        if not directory.is_dir():
            raise DatasetError(f"{directory}: split '{split}' not found")
        arrays = {}
        for name in ("rah", "bev", "stamps", "sequence", "frame", "lidar_offsets", "lidar_points"):
            path = directory / f"{name}.npy"
            try:
                arrays[name] = np.load(path, mmap_mode="r")
            except FileNotFoundError:
                raise DatasetError(f"{path}: missing") from None
            except (OSError, ValueError) as exc:
                raise DatasetError(f"{path}: unreadable ({exc})") from None
        n = arrays["rah"].shape[0]
        for name in ("bev", "stamps", "sequence", "frame"):
            if arrays[name].shape[0] != n:
                raise DatasetError(f"{directory}: {name}.npy has {arrays[name].shape[0]} rows, rah.npy {n}")
        if arrays["rah"].shape[1:] != self.meta.grid.shape or arrays["bev"].shape[1:] != self.meta.grid.shape:
            raise DatasetError(f"{directory}: image shape does not match the grid {self.meta.grid.shape}")
        if arrays["lidar_offsets"].shape != (n + 1,):
            raise DatasetError(f"{directory}: lidar_offsets.npy must have {n + 1} entries")
        self.rah = arrays["rah"]
        self.bev = arrays["bev"]
        self.stamps = arrays["stamps"]
        self.sequence = arrays["sequence"]
        self.frame = arrays["frame"]
        self.lidar_offsets = arrays["lidar_offsets"]
        self.lidar_points = arrays["lidar_points"]
        # Row where each frame's sequence starts, for history lookups.
        starts = np.zeros(n, dtype=np.int64)
        if n:
            change = np.flatnonzero(np.diff(self.sequence) != 0) + 1
            bounds = np.concatenate([[0], change])
            lengths = np.diff(np.concatenate([bounds, [n]]))
            starts = np.repeat(bounds, lengths)
        self.sequence_start = starts

    def __len__(self) -> int:
        return int(self.rah.shape[0])

    def scene_of(self, index: int) -> str:
        return self.meta.sequences[int(self.sequence[index])].scene

    def scenes(self) -> np.ndarray:
        names = np.array([s.scene for s in self.meta.sequences])
        return names[np.asarray(self.sequence)] if len(self) else np.array([], dtype=str)

    def rah_history(self, index: int, history: int) -> np.ndarray:
        """``[history, H, W]`` float32, oldest first; frames before the sequence start repeat its first."""
        rows = np.maximum(np.arange(index - history + 1, index + 1), self.sequence_start[index])
        return np.asarray(self.rah[rows], dtype=np.float32)

    def lidar(self, index: int) -> np.ndarray:
        return np.asarray(self.lidar_points[self.lidar_offsets[index] : self.lidar_offsets[index + 1]])


def torch_dataset(root: str | Path, split: str, history: int = 1, augment_flip: bool = False, seed: int = 0):
    """A ``torch.utils.data.Dataset`` of dicts ``rah [history, H, W]``, ``bev [1, H, W]`` (float32, [0, 1])."""
    import torch

    data = DatasetSplit(root, split)

    class RadarBEVDataset(torch.utils.data.Dataset):
        def __init__(self):
            self.data = data
            self.history = history
            self.augment_flip = augment_flip
            self.generator = np.random.default_rng(seed)

        def __len__(self) -> int:
            return len(self.data)

        def __getitem__(self, index: int) -> dict:
            rah = self.data.rah_history(index, self.history)
            bev = np.asarray(self.data.bev[index], dtype=np.float32)[None]
            if self.augment_flip and self.generator.random() < 0.5:
                # Mirror about the boresight: valid for a symmetric azimuth grid.
                rah, bev = rah[..., ::-1].copy(), bev[..., ::-1].copy()
            return {"rah": torch.from_numpy(rah), "bev": torch.from_numpy(bev), "index": index}

    return RadarBEVDataset()
