"""Radar frames paired with the LiDAR scan nearest in time, streaming."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .messages import LidarMessage, PoseMessage, RadarMessage


@dataclass
class PairedFrame:
    radar: RadarMessage
    lidar: LidarMessage


def pair_frames(messages, max_offset_s: float = 0.05, poses: list | None = None, stats: dict | None = None):
    """Pair every radar frame with the LiDAR scan nearest in time (at most ``max_offset_s`` away).

    Streams: a radar frame is resolved once a scan later than it by more than the maximum
    offset has arrived (or at the end). Pose messages are appended to ``poses``. ``stats``
    receives the counts of paired and unpaired frames.
    """
    max_offset = int(round(max_offset_s * 1e9))
    lidar: list[LidarMessage] = []
    pending: list[RadarMessage] = []
    stats = stats if stats is not None else {}
    stats.setdefault("paired", 0)
    stats.setdefault("unpaired", 0)

    def resolve(radar: RadarMessage):
        if not lidar:
            stats["unpaired"] += 1
            return None
        stamps = np.array([s.stamp_ns for s in lidar])
        best = int(np.argmin(np.abs(stamps - radar.stamp_ns)))
        if abs(int(stamps[best]) - radar.stamp_ns) > max_offset:
            stats["unpaired"] += 1
            return None
        stats["paired"] += 1
        return PairedFrame(radar, lidar[best])

    for msg in messages:
        if isinstance(msg, RadarMessage):
            pending.append(msg)
        elif isinstance(msg, LidarMessage):
            lidar.append(msg)
            latest = msg.stamp_ns
            while pending and pending[0].stamp_ns + max_offset < latest:
                pair = resolve(pending.pop(0))
                if pair:
                    yield pair
            horizon = (pending[0].stamp_ns if pending else latest) - 2 * max_offset
            while len(lidar) > 2 and lidar[1].stamp_ns < horizon:
                lidar.pop(0)
        elif isinstance(msg, PoseMessage) and poses is not None:
            poses.append(msg)
    for radar in pending:
        pair = resolve(radar)
        if pair:
            yield pair
