"""How the antenna array is mounted on the rig: which radar-frame axes ``antenna_cfg.txt`` points along.

``antenna_cfg.txt`` gives element positions ``[azimuth, elevation]`` in half wavelengths, in the
chip's own layout. Where those axes point in the radar frame (REP-103: x forward, y left, z up)
depends on how the board is mounted, not on the chip:

* ``coloradar`` (default): the ColoRadar rig, as the dataset's own processing reads it (ARPG's
  heatmaps and point clouds, and the paper's code, which pairs those images with the LiDAR). A
  target on the left (+y) gives the phase progression ``exp(+j pi p sin(az))`` along increasing
  azimuth position ``p``, so the array's azimuth axis points to -y; the elevation axis, by the same
  reading of ARPG's elevation FFT and ``z = r sin(el)``, points to -z. That is TI's upright board
  rolled 180 deg about x.
* ``ti_upright``: the board as TI documents it upright (AWR1843BOOST): azimuth axis along +y,
  elevation axis along +z, so a target on the left gives ``exp(-j pi p sin(az))``. This is the
  mirror image of ``coloradar`` in azimuth (and in elevation).

Everything that relates ADC phase to a direction (RAH, OS-CFAR, ColoRadar heatmaps, the simulator)
reads the signs from one :class:`ArrayOrientation`; images and clouds downstream are always in the
radar frame, whatever the mounting. See docs/orientation.md for the evidence.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ARRAY_ORIENTATIONS = ("coloradar", "ti_upright")
DEFAULT_ARRAY_ORIENTATION = "coloradar"

# name -> (radar-frame y of the +azimuth axis, radar-frame z of the +elevation axis, roll in degrees
# relative to TI's upright board)
_AXES = {"coloradar": (-1.0, -1.0, 180.0), "ti_upright": (1.0, 1.0, 0.0)}


class ArrayOrientationError(ValueError):
    """An unknown mounting name."""


@dataclass(frozen=True)
class ArrayOrientation:
    name: str = DEFAULT_ARRAY_ORIENTATION

    def __post_init__(self) -> None:
        if self.name not in _AXES:
            raise ArrayOrientationError(
                f"array_orientation must be one of {', '.join(ARRAY_ORIENTATIONS)}, got {self.name!r}"
            )

    @classmethod
    def parse(cls, value: str | ArrayOrientation | None) -> ArrayOrientation:
        if isinstance(value, ArrayOrientation):
            return value
        if value is None:
            return cls()
        if not isinstance(value, str):
            raise ArrayOrientationError(f"array_orientation must be a string, got {value!r}")
        return cls(value.strip().lower())

    @property
    def azimuth_axis_y(self) -> float:
        """+1 or -1: the radar-frame y direction of increasing antenna_cfg azimuth position."""
        return _AXES[self.name][0]

    @property
    def elevation_axis_z(self) -> float:
        """+1 or -1: the radar-frame z direction of increasing antenna_cfg elevation position."""
        return _AXES[self.name][1]

    @property
    def roll_deg(self) -> float:
        """Roll of the board about the radar's x axis, relative to TI's upright board."""
        return _AXES[self.name][2]

    @property
    def steering_sign(self) -> float:
        """``s`` in the element phase ``exp(j s pi (f / F_design) p sin(az))`` of a target at azimuth ``az``.

        The IF phase grows with the round-trip delay, so an element displaced by ``d`` along the
        azimuth axis is ``d * azimuth_axis_y * sin(az)`` closer to the target: ``s = -azimuth_axis_y``.
        """
        return -self.azimuth_axis_y

    @property
    def elevation_steering_sign(self) -> float:
        """The same as :attr:`steering_sign` for elevation: ``-elevation_axis_z``."""
        return -self.elevation_axis_z

    @property
    def mirrored(self) -> ArrayOrientation:
        """The other mounting (mirror image in azimuth)."""
        return ArrayOrientation("ti_upright" if self.name == "coloradar" else "coloradar")

    def element_positions_m(self, positions_half_wavelengths: np.ndarray, unit_m: float) -> np.ndarray:
        """antenna_cfg ``[azimuth, elevation]`` positions as radar-frame ``(N, 3)`` metres (x = 0)."""
        positions = np.asarray(positions_half_wavelengths, dtype=np.float64)
        out = np.zeros((positions.shape[0], 3))
        out[:, 1] = self.azimuth_axis_y * positions[:, 0] * unit_m
        out[:, 2] = self.elevation_axis_z * positions[:, 1] * unit_m
        return out

    def describe(self) -> dict:
        return {
            "array_orientation": self.name,
            "azimuth_axis_y": self.azimuth_axis_y,
            "elevation_axis_z": self.elevation_axis_z,
            "roll_deg": self.roll_deg,
        }


def model_mounting_mismatch(trained: str | None, configured: str) -> str | None:
    """Why a model trained on recordings mounted ``trained`` must not run on a radar mounted ``configured``
    (None: it may; models exported before the setting existed carry no mounting and are accepted)."""
    if trained is None or trained == configured:
        return None
    return (
        f"the model was trained on recordings of a radar mounted '{trained}', but this radar is mounted "
        f"'{configured}' (array_orientation): set array_orientation to '{trained}' if that is your rig "
        "(radar-diffusion check-orientation tells), or use a model trained on your mounting"
    )


__all__ = [
    "ARRAY_ORIENTATIONS",
    "DEFAULT_ARRAY_ORIENTATION",
    "ArrayOrientation",
    "ArrayOrientationError",
    "model_mounting_mismatch",
]
