"""``python -m radar_diffusion_ros.cli`` (also what ``torchrun -m radar_diffusion_ros.cli train ...`` runs)."""

import sys

from . import main

sys.exit(main())
