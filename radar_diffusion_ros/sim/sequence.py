"""A simulated recording: one scene, a rig trajectory through it and the stamps of every sensor."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..geometry import RigidTransform, SensorRig
from ..radar.config import RadarConfig
from .lidar import LidarSimParams, LidarSimulator
from .radar import RadarSimParams, RadarSimulator, SimulationError
from .scenes import Scene, Trajectory


@dataclass(frozen=True)
class SequenceParams:
    num_frames: int = 200
    radar_rate_hz: float = 10.0
    lidar_rate_hz: float = 10.0
    pose_rate_hz: float = 20.0
    stamp_jitter_s: float = 0.002
    start_stamp_s: float = 1_600_000_000.0
    speed_mps: float | None = None

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class RadarFrameSim:
    stamp_ns: int
    samples: np.ndarray  # int16 interleaved I/Q
    num_scatterers: int


@dataclass
class LidarScanSim:
    stamp_ns: int
    points: np.ndarray  # (N, 4) float32 in the LiDAR frame


class SequenceSimulator:
    """One recorded sequence: a scene, a trajectory and the stamps of every sensor."""

    def __init__(
        self,
        scene: Scene,
        seed: int,
        rig: SensorRig | None = None,
        config: RadarConfig | None = None,
        radar_params: RadarSimParams | None = None,
        lidar_params: LidarSimParams | None = None,
        params: SequenceParams | None = None,
    ):
        self.scene = scene
        self.seed = seed
        self.rig = rig or SensorRig.coloradar()
        self.params = params or SequenceParams()
        for name, transform in (("radar", self.rig.base_to_radar), ("lidar", self.rig.base_to_lidar)):
            if abs(transform.rotation[2, 2] - 1.0) > 1e-3:
                raise SimulationError(f"the 2.5-D simulator needs a level {name} (rotation about z only) in the rig")
        self.radar = RadarSimulator(config, radar_params)
        self.lidar = LidarSimulator(lidar_params)
        rng = np.random.default_rng([seed, 1])
        p = self.params
        duration = p.num_frames / p.radar_rate_hz + 1.0
        self.trajectory = Trajectory.along_path(
            scene.path, scene.path_closed, duration, rng, self.rig.base_to_radar.yaw_rad, speed_mps=p.speed_mps
        )
        t0_ns = int(round(p.start_stamp_s * 1e9)) + int(seed % 100_000) * 1_000_000_000
        self.t0_ns = t0_ns
        k = np.arange(p.num_frames)
        jitter = rng.normal(0, p.stamp_jitter_s, p.num_frames)
        radar_t = 0.2 + k / p.radar_rate_hz + jitter
        lidar_offset = rng.uniform(0.0, 1.0 / p.lidar_rate_hz)
        num_lidar = int(math.ceil((p.num_frames / p.radar_rate_hz) * p.lidar_rate_hz)) + 2
        lidar_t = 0.2 - 0.5 / p.lidar_rate_hz + lidar_offset + np.arange(num_lidar) / p.lidar_rate_hz
        lidar_t += rng.normal(0, p.stamp_jitter_s, num_lidar)
        lidar_t = lidar_t[(lidar_t >= 0) & (lidar_t <= self.trajectory.duration_s - 0.05)]
        pose_t = np.arange(0.0, self.trajectory.duration_s - 0.05, 1.0 / p.pose_rate_hz)
        self.radar_times_s = np.sort(radar_t)
        self.lidar_times_s = np.sort(lidar_t)
        self.pose_times_s = pose_t

    def stamp_ns(self, t_s: float) -> int:
        return self.t0_ns + int(round(t_s * 1e9))

    def base_pose(self, t_s: float) -> RigidTransform:
        position, yaw = self.trajectory.state(t_s)
        return RigidTransform.from_yaw(yaw, position)

    def radar_pose(self, t_s: float) -> RigidTransform:
        return self.base_pose(t_s) @ self.rig.base_to_radar

    def lidar_pose(self, t_s: float) -> RigidTransform:
        return self.base_pose(t_s) @ self.rig.base_to_lidar

    def radar_velocity(self, t_s: float, dt_s: float = 0.005) -> np.ndarray:
        return (self.radar_pose(t_s + dt_s).translation - self.radar_pose(t_s - dt_s).translation) / (2 * dt_s)

    def radar_frame(self, index: int) -> RadarFrameSim:
        t = float(self.radar_times_s[index])
        rng = np.random.default_rng([self.seed, 2, index])
        scatterers = self.radar.scatterers(self.scene, self.radar_pose(t), self.radar_velocity(t), rng)
        return RadarFrameSim(self.stamp_ns(t), self.radar.samples(scatterers, rng), len(scatterers))

    def lidar_scan(self, index: int) -> LidarScanSim:
        t = float(self.lidar_times_s[index])
        rng = np.random.default_rng([self.seed, 3, index])
        return LidarScanSim(self.stamp_ns(t), self.lidar.scan(self.scene, self.lidar_pose(t), rng))

    def ground_truth(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Stamps (ns), base positions (N, 3) and quaternions (N, 4, x y z w) in the world frame."""
        stamps, positions, quats = [], [], []
        for t in self.pose_times_s:
            pose = self.base_pose(float(t))
            stamps.append(self.stamp_ns(float(t)))
            positions.append(pose.translation)
            quats.append(pose.quaternion)
        return np.array(stamps, dtype=np.int64), np.array(positions), np.array(quats)

    def recording_events(self) -> list[tuple[int, int, int]]:
        """``(stamp_ns, sensor, index)`` of every radar frame (sensor 0), LiDAR scan (1) and ground-truth
        pose (2, an index into :meth:`ground_truth`) in recording order."""
        events = [(self.stamp_ns(float(t)), 0, i) for i, t in enumerate(self.radar_times_s)]
        events += [(self.stamp_ns(float(t)), 1, i) for i, t in enumerate(self.lidar_times_s)]
        events += [(self.stamp_ns(float(t)), 2, i) for i, t in enumerate(self.pose_times_s)]
        return sorted(events)

    def describe(self) -> dict:
        return {
            "scene": self.scene.describe(),
            "seed": self.seed,
            "sequence": self.params.to_dict(),
            "radar": self.radar.params.to_dict(),
            "lidar": self.lidar.params.to_dict(),
        }
