"""lidarplace: where to mount LiDARs on a vehicle, scored by ray-cast LiDAR occupancy %LO_k.

Pipeline: vehicle -> lidar -> raycast -> occupancy -> evaluate -> optimize -> rl -> report.
"""

import os as _os

# OpenMP threads that busy-wait for their next task (libgomp's default, read once when torch loads)
# take the cores from Dr.Jit's ray casting between updates, and from everything else on a busy
# machine: under load training ran at 1.7-3.5 steps/s with them and 13-19 with passive waiting
# (issue 12; `make bench` rl and startup, contended). Set before anything here imports torch; a
# value the user set wins.
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from .errors import InputError
from .evaluate import Evaluation, Evaluator, MetricSpec, evaluate
from .lidar import LidarModel, Mount, get_lidar, list_presets
from .loader import load_vehicle
from .occupancy import Cylinder, cell_scores, occupancy
from .vehicle import Vehicle

__version__ = "0.1.0"

__all__ = [
    "Cylinder",
    "Evaluation",
    "Evaluator",
    "InputError",
    "LidarModel",
    "MetricSpec",
    "Mount",
    "Vehicle",
    "cell_scores",
    "evaluate",
    "get_lidar",
    "list_presets",
    "load_vehicle",
    "occupancy",
]
