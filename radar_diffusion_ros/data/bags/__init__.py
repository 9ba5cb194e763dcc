"""One damage-tolerant reader of ROS 1 and ROS 2 bags, for replay, ``process``, ``prepare`` and odometry.

:class:`~.reader.BagSource` reads a bag's index with rosbags' AnyReader; a bag AnyReader cannot
open (a ROS 1 bag cut short has no index; an MCAP without its summary) or a bare ``.mcap`` /
``.db3`` file is read record by record by :func:`~.salvage.salvage` up to the first damage.
ColoRadar's reader of a run (:class:`radar_diffusion_ros.data.coloradar.BagRecording`) is built on it.
"""

from .errors import BagError
from .reader import SALVAGED_TOPICS, BagSource
from .salvage import salvage

__all__ = ["SALVAGED_TOPICS", "BagError", "BagSource", "salvage"]
