"""Compatibility name of :mod:`radar_diffusion_ros.data.scenes` (the scene kinds, one per module).

Import from ``radar_diffusion_ros.data.scenes``; this module only re-exports it so that code
written against the former single module keeps working.
"""

from .scenes import *  # noqa: F403
from .scenes import __all__  # noqa: F401
