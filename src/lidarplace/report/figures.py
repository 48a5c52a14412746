"""Matplotlib figures of a placement, its coverage and how it was found (Agg; PNG and SVG): the
public names of the figure modules in one place.

Every ``*_figure`` function is pure: arrays in, a :class:`matplotlib.figure.Figure` out (built
without pyplot, so no global figure state). ``save_figure`` writes one atomically;
``evaluation_figures`` / ``optimize_figures`` / ``training_figures`` / ``critic_figures`` write
the set that belongs beside a run's result into ``RUN_DIR/figures/``.

One module per figure family: :mod:`.style` (colours, viewpoints, shared drawing helpers),
:mod:`.cylinder` (the unrolled test cylinder), :mod:`.scene` (3D views), :mod:`.surface_map`
(values over the surface), :mod:`.critic`, :mod:`.curves` (training, path, optimizers),
:mod:`.vehicle_views` (a vehicle's regions and candidates), :mod:`.output` (writing) and
:mod:`.run_figures` (the sets beside a run). New figures go in a new module; add its public names here.

Frame: x forward, y left, z up, metres. Unrolled cylinder: azimuth phi = atan2(y, x) in degrees
(0 front, 90 left, 180 back, 270 right) across, height up.
"""

from __future__ import annotations

# The %LO of one more sensor is computed in lidarplace.evaluate; its names stay importable here.
from ..evaluate import NextSensorMap, candidate_positions, lift_candidates, next_sensor_map, next_sensor_scores
from .critic import critic_correlation, critic_figure, critic_figures
from .curves import (
    TRAIN_CURVE_KEYS,
    X_KEYS,
    curve_columns,
    is_train_curve,
    moving_average,
    optimizer_progress_figure,
    position_path_figure,
    train_curve_figure,
    training_curves_figure,
    write_train_curve,
)
from .cylinder import cylinder_figure
from .output import figure_bytes, progress_bar, save_figure
from .run_figures import (
    PATH_KEYS,
    cylinder_size,
    evaluation_figures,
    find_bound,
    optimize_figures,
    optimizer_histories,
    path_array,
    preview_mesh,
    training_figures,
)
from .scene import scene_figure
from .style import (
    BLIND_COLOR,
    DPI,
    FORMATS,
    SCENE_VIEWS,
    SENSOR_COLOR,
    STATIC_MAX_FACES,
    SURFACE_VIEWS,
    VEHICLE_COLOR,
    View,
    count_colors,
    decimate_faces,
    mount_positions,
)
from .surface_map import surface_heatmap_figure
from .vehicle_views import vehicle_views_figure, write_vehicle_views

__all__ = [
    "BLIND_COLOR", "DPI", "FORMATS", "NextSensorMap", "PATH_KEYS", "SCENE_VIEWS", "SENSOR_COLOR", "STATIC_MAX_FACES",
    "SURFACE_VIEWS", "VEHICLE_COLOR", "View", "X_KEYS", "candidate_positions", "count_colors", "critic_correlation",
    "critic_figure", "critic_figures", "curve_columns", "cylinder_figure", "cylinder_size", "decimate_faces",
    "evaluation_figures", "figure_bytes", "find_bound", "lift_candidates", "mount_positions", "moving_average",
    "next_sensor_map", "next_sensor_scores", "optimize_figures", "optimizer_histories", "optimizer_progress_figure",
    "path_array", "position_path_figure", "preview_mesh", "progress_bar", "save_figure", "scene_figure",
    "surface_heatmap_figure", "TRAIN_CURVE_KEYS", "is_train_curve", "train_curve_figure", "write_train_curve",
    "training_curves_figure", "training_figures", "vehicle_views_figure", "write_vehicle_views",
]
