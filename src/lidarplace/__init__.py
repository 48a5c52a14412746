"""lidarplace: where to mount LiDARs on a vehicle, scored by ray-cast LiDAR occupancy %LO_k.

Pipeline: vehicle -> lidar -> raycast -> occupancy -> evaluate -> optimize -> rl -> report.
"""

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
