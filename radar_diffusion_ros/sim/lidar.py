"""Synthetic LiDAR scans (Ouster OS1-64): 64 beams over +-16.6 deg, 1024 columns, Gaussian range
noise, dropouts, floor and ceiling returns, porous vegetation; float32 ``x y z intensity`` in the
LiDAR frame."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..geometry import RigidTransform
from .raycast import cast
from .scenes import Scene, material_array


@dataclass(frozen=True)
class LidarSimParams:
    beams: int = 64
    columns: int = 1024
    elevation_max_deg: float = 16.6
    elevation_min_deg: float = -16.6
    min_range_m: float = 0.5
    max_range_m: float = 40.0
    range_noise_m: float = 0.015
    dropout: float = 0.005
    intensity_scale: float = 1000.0

    def to_dict(self) -> dict:
        return asdict(self)


class LidarSimulator:
    """OS1-64-like scans (points in the LiDAR frame)."""

    def __init__(self, params: LidarSimParams | None = None):
        self.params = params or LidarSimParams()
        p = self.params
        self.elevations = np.deg2rad(np.linspace(p.elevation_max_deg, p.elevation_min_deg, p.beams))
        self.azimuths = 2 * np.pi * np.arange(p.columns) / p.columns
        self.porosity = material_array("lidar_porosity")
        self.reflectivity = material_array("lidar_reflectivity")
        self.face_roughness = material_array("face_roughness_m")

    def scan(self, scene: Scene, lidar_pose: RigidTransform, rng: np.random.Generator) -> np.ndarray:
        p = self.params
        origin = lidar_pose.translation
        hits = cast(
            scene.geometry,
            origin,
            lidar_pose.yaw_rad + self.azimuths,
            np.tan(self.elevations),
            p.max_range_m,
            self.porosity,
            rng,
        )
        found = np.isfinite(hits.t)
        cos_el = np.cos(self.elevations)[:, None]
        rng3d = hits.t / cos_el
        found &= (rng3d >= p.min_range_m) & (rng3d <= p.max_range_m)
        if p.dropout > 0:
            found &= rng.random(found.shape) >= p.dropout
        points = hits.points()[found]
        normals = hits.normals(scene.geometry)[found]
        materials = hits.materials(scene.geometry)[found]
        vec = points - origin
        distance = np.linalg.norm(vec, axis=1)
        u = vec / distance[:, None]
        noisy = distance + rng.normal(0.0, p.range_noise_m, distance.size)
        points = origin + u * noisy[:, None]
        cos_inc = np.abs(np.einsum("ij,ij->i", u, normals))
        intensity = (
            p.intensity_scale * self.reflectivity[materials] * (0.2 + 0.8 * cos_inc) / (1 + (distance / 15.0) ** 2)
        )
        local = (points - origin) @ lidar_pose.rotation
        out = np.empty((local.shape[0], 4), dtype=np.float32)
        out[:, :3] = local
        out[:, 3] = intensity
        return out
