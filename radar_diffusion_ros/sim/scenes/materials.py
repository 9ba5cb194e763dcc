"""Materials of scene surfaces: radar backscatter, multipath mirror strength, LiDAR reflectivity."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Material:
    """Radar backscatter ``sigma0(theta) = diffuse cos^n(theta) + specular exp(-(theta / width)^2)``.

    ``mirror`` is the amplitude reflection coefficient used for multipath; LiDAR returns use
    ``lidar_reflectivity`` (0-1) and let rays through with ``lidar_porosity``.
    """

    name: str
    radar_diffuse: float
    radar_exponent: float
    radar_specular: float
    specular_width_deg: float
    mirror: float
    lidar_reflectivity: float
    lidar_porosity: float = 0.0
    radar_porosity: float = 0.0
    face_roughness_m: float = 0.0  # horizontal faces (tops, undersides) are this uneven


MATERIALS: tuple[Material, ...] = (
    Material("drywall", 0.10, 3.0, 0.4, 7.0, 0.35, 0.75),
    Material("concrete", 0.12, 2.5, 0.4, 8.0, 0.45, 0.55),
    Material("brick", 0.12, 2.2, 0.3, 10.0, 0.4, 0.45),
    Material("rock", 0.15, 1.5, 0.15, 18.0, 0.25, 0.35, face_roughness_m=0.1),
    Material("metal", 0.10, 3.0, 3.0, 5.0, 0.9, 0.6),
    Material("wood", 0.06, 2.5, 0.35, 9.0, 0.25, 0.6),
    Material("plastic", 0.03, 2.5, 0.2, 8.0, 0.15, 0.7),
    Material("fabric", 0.015, 1.5, 0.02, 15.0, 0.05, 0.5),
    # Foliage: -15 dB, the low end of measured W-band canopy backscatter (about -10 to -15 dB at 35-95 GHz);
    # it was -22 dB, which left bushes and trees almost invisible to the radar while the LiDAR drew them.
    Material(
        "foliage", 0.03, 1.0, 0.0, 20.0, 0.05, 0.35, lidar_porosity=0.45, radar_porosity=0.5, face_roughness_m=1.2
    ),
    Material("grass", 0.004, 1.0, 0.0, 20.0, 0.05, 0.3, lidar_porosity=0.35, radar_porosity=0.7, face_roughness_m=0.4),
    Material("bark", 0.08, 1.5, 0.25, 15.0, 0.2, 0.3),
    Material("fence", 0.05, 1.5, 0.5, 10.0, 0.3, 0.5, lidar_porosity=0.7, radar_porosity=0.3),
    Material("floor", 0.012, 3.0, 0.0, 5.0, 0.3, 0.5),
    Material("ceiling", 0.01, 3.0, 0.0, 5.0, 0.2, 0.7),
    Material("gravel", 0.03, 1.5, 0.0, 5.0, 0.15, 0.3),
    Material("lawn", 0.008, 1.5, 0.0, 5.0, 0.05, 0.25),
    Material("asphalt", 0.012, 2.5, 0.0, 5.0, 0.25, 0.15),
)
MATERIAL_INDEX = {m.name: i for i, m in enumerate(MATERIALS)}


def material_array(attribute: str) -> np.ndarray:
    return np.array([getattr(m, attribute) for m in MATERIALS], dtype=np.float64)
