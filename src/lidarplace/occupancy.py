"""The test cylinder, its cells and the LiDAR-occupancy metric %LO_k (pure functions).

Cell (i, j) of a wall point: ``i = floor(phi / (2 pi) * N_a)`` with ``phi = atan2(y, x)`` in
[0, 2 pi) and ``j = floor(z / h * N_h)``. For a cell seen by ``n`` sensors, the base-2 metric of
Kim & Park gives ``m = min(n, k)`` and ``lob_k = (2 - 0.5**(m-1)) / (2 - 0.5**(k-1))`` (0 for m = 0);
%LO_k is the mean over all cells. Berens et al.'s variants are options of :func:`cell_scores`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .errors import InputError

WEIGHTINGS = ("base2", "base4", "linear", "binary")
"""Metric variants: Kim & Park's base-2 (default), Berens et al.'s base-4, linear n/k, binary n >= p."""

SECTORS = ("front", "left", "back", "right")
"""Azimuth sectors of 90 degrees centred on +x, +y, -x, -y."""


@dataclass(frozen=True)
class Cylinder:
    """The test cylinder around the vehicle, centred on its bounding box in x and y."""

    radius: float = 10.0
    """Wall radius, metres."""
    height: float = 4.0
    """Wall top, metres above the ground (the wall starts at z = 0)."""
    cell_size: float = 0.2
    """Cell edge, metres: N_a = round(2 pi r / d), N_h = round(h / d)."""
    n_azimuth_override: int | None = None
    """Use this many azimuth cells instead of the cell size's (multi-resolution score)."""
    n_height_override: int | None = None
    """Use this many rows instead of the cell size's."""

    def __post_init__(self) -> None:
        for name in ("radius", "height", "cell_size"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"cylinder {name} must be a positive number of metres, got {v!r}")
        if self.n_azimuth < 1 or self.n_height < 1:
            raise InputError(
                f"cylinder r={self.radius} h={self.height} d={self.cell_size} has no cells "
                f"({self.n_azimuth} x {self.n_height})"
            )

    @property
    def n_azimuth(self) -> int:
        """N_a, azimuth cells."""
        if self.n_azimuth_override is not None:
            return int(self.n_azimuth_override)
        return int(round(2 * math.pi * self.radius / self.cell_size))

    @property
    def n_height(self) -> int:
        """N_h, rows."""
        if self.n_height_override is not None:
            return int(self.n_height_override)
        return int(round(self.height / self.cell_size))

    @property
    def shape(self) -> tuple[int, int]:
        """(N_a, N_h)."""
        return self.n_azimuth, self.n_height

    @property
    def n_cells(self) -> int:
        return self.n_azimuth * self.n_height

    def with_grid(self, n_azimuth: int, n_height: int) -> "Cylinder":
        """The same wall cut into another grid."""
        return Cylinder(self.radius, self.height, self.cell_size, int(n_azimuth), int(n_height))

    def to_dict(self) -> dict:
        d = asdict(self)
        d["grid"] = list(self.shape)
        return d


# --- geometry ------------------------------------------------------------------------------

class NumpyOps:
    """The array operations :func:`wall_distance` needs, for NumPy (Dr.Jit arrays bring their own)."""

    select = staticmethod(np.where)
    sqrt = staticmethod(np.sqrt)
    abs = staticmethod(np.abs)
    maximum = staticmethod(np.maximum)


def wall_distance(ops, o, d, radius: float, height: float, max_range: float):
    """Distance along unit rays from inside the cylinder to its wall, the hit height, and validity.

    o, d : (ox, oy, oz), (dx, dy, dz) component arrays (NumPy or Dr.Jit, through ``ops``), metres.
    One function for the float64 reference and the fused float32 kernel.
    """
    ox, oy, oz = o
    dx, dy, dz = d
    a = dx * dx + dy * dy
    b = ox * dx + oy * dy
    c = ox * ox + oy * oy - radius * radius
    t = (-b + ops.sqrt(ops.maximum(b * b - a * c, 0.0))) / ops.maximum(a, 1e-12)
    z = oz + t * dz
    valid = (a > 1e-12) & (t > 0.0) & (t <= max_range) & (z >= 0.0) & (z < height)
    return t, z, valid


def wall_hits(
    origins: np.ndarray, directions: np.ndarray, cylinder: Cylinder, max_range: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where rays from inside the cylinder meet its wall.

    origins : (n, 3) float64, metres, vehicle frame (inside the cylinder)
    directions : (n, 3) float64, unit vectors
    Returns t : (n,) float64 distance to the wall (inf where none), cell : (n,) int64 flat cell
    index ``i * N_h + j`` (-1 where the ray misses the wall's height band or is out of range),
    and valid : (n,) bool.
    """
    o = np.asarray(origins, dtype=np.float64)
    d = np.asarray(directions, dtype=np.float64)
    t, _, valid = wall_distance(NumpyOps, o.T, d.T, cylinder.radius, cylinder.height, max_range)
    points = o + np.where(valid, t, 0.0)[:, None] * d
    cell = np.where(valid, cell_index(points, cylinder), -1)
    return np.where(valid, t, np.inf), cell, valid


def cell_index(points: np.ndarray, cylinder: Cylinder) -> np.ndarray:
    """points : (n, 3) float64 on the wall -> (n,) int64 flat index ``i * N_h + j`` (clipped)."""
    n_a, n_h = cylinder.shape
    phi = np.mod(np.arctan2(points[:, 1], points[:, 0]), 2 * np.pi)
    i = np.minimum(np.floor(phi / (2 * np.pi) * n_a).astype(np.int64), n_a - 1)
    j = np.clip(np.floor(points[:, 2] / cylinder.height * n_h).astype(np.int64), 0, n_h - 1)
    return i * n_h + j


def cell_azimuths(cylinder: Cylinder) -> np.ndarray:
    """(N_a,) float64, radians: the centre azimuth of each column."""
    n_a = cylinder.n_azimuth
    return (np.arange(n_a) + 0.5) * 2 * np.pi / n_a


# --- metric --------------------------------------------------------------------------------

def cell_scores(
    counts: np.ndarray, k: int, weighting: str = "base2", threshold: int = 1
) -> np.ndarray:
    """Per-cell lob_k from per-cell sensor counts.

    counts : (...) int, how many sensors see each cell; k : sensors placed (k >= 1).
    weighting: ``base2`` (2 - 0.5^(m-1)) / (2 - 0.5^(k-1)), ``base4`` (4 - 4^-(m-1)) / (4 - 4^-(k-1)),
    ``linear`` m / k, or ``binary`` 1 where n >= threshold. m = min(n, k); m = 0 scores 0.
    Returns float64 array of counts' shape, each in [0, 1].
    """
    if k < 1:
        raise InputError(f"k must be at least 1, got {k}")
    if weighting not in WEIGHTINGS:
        raise InputError(f"unknown weighting {weighting!r}; known: {', '.join(WEIGHTINGS)}")
    if threshold < 1:
        raise InputError(f"threshold must be at least 1, got {threshold}")
    n = np.asarray(counts)
    m = np.minimum(n, k).astype(np.float64)
    if weighting == "binary":
        return (n >= threshold).astype(np.float64)
    if weighting == "linear":
        return m / k
    base = 2.0 if weighting == "base2" else 4.0
    inv = 1.0 / base
    num = base - inv ** (m - 1.0)
    den = base - inv ** (k - 1.0)
    return np.where(m > 0, num / den, 0.0)


def sector_weights(cylinder: Cylinder, weights: dict[str, float] | None) -> np.ndarray | None:
    """(N_a,) float64 column weights from per-sector weights (front/left/back/right), or None."""
    if not weights:
        return None
    unknown = set(weights) - set(SECTORS)
    if unknown:
        raise InputError(f"unknown sector(s) {', '.join(sorted(unknown))}; known: {', '.join(SECTORS)}")
    w = np.array([float(weights.get(s, 1.0)) for s in SECTORS])
    if np.any(w < 0) or not np.all(np.isfinite(w)) or w.sum() <= 0:
        raise InputError(f"sector weights must be finite, >= 0 and not all 0: {weights}")
    phi = cell_azimuths(cylinder)
    sector = np.floor(np.mod(phi + np.pi / 4, 2 * np.pi) / (np.pi / 2)).astype(int) % 4
    return w[sector]


NORMALISATIONS = ("weights", "cells")
"""How a sector-weighted score is normalised: by the sum of the cell weights (ours: 1 when every cell
scores 1) or by the cell count (Berens et al.'s GeneticOpt ``metrics.py``: ``(lob * weight).sum() /
(n_azimuth * n_z)``, which exceeds 1 when weights exceed 1). Without sector weights both are the mean."""


def occupancy(
    counts: np.ndarray,
    k: int,
    weighting: str = "base2",
    threshold: int = 1,
    column_weights: np.ndarray | None = None,
    normalisation: str = "weights",
) -> float:
    """%LO_k: the (optionally column-weighted) mean of :func:`cell_scores` over the (N_a, N_h) grid,
    the weighted sum divided by the weights' sum (``normalisation="weights"``) or by the cell count
    (``"cells"``, Berens et al.'s)."""
    if normalisation not in NORMALISATIONS:
        raise InputError(f"unknown normalisation {normalisation!r}; known: {', '.join(NORMALISATIONS)}")
    s = cell_scores(counts, k, weighting, threshold)
    if column_weights is None:
        return float(s.mean())
    w = np.broadcast_to(np.asarray(column_weights, dtype=np.float64)[:, None], s.shape)
    return float((s * w).sum() / (w.sum() if normalisation == "weights" else s.size))


def counts_from_visibility(visibility: np.ndarray) -> np.ndarray:
    """(k, N_a, N_h) bool -> (N_a, N_h) int32 sensors seeing each cell."""
    return np.asarray(visibility, dtype=bool).sum(axis=0, dtype=np.int32)


MULTIRES_GRIDS = tuple(range(120, 1201, 60))
"""Azimuth grid sizes of Berens et al.'s multi-resolution score; each with N_h = grid / 15."""


def multires_area(grid_sizes: np.ndarray, scores: np.ndarray, normalised: bool = True) -> float:
    """Area under %LO over azimuth grid size, by the trapezoid rule: divided by the grid range
    (1,080 for 120..1200) so it lies in [0, 1] (ours), or the raw area (``normalised=False``: Berens et
    al.'s ``sklearn.metrics.auc(grid_sizes, scores)``, up to 1,080)."""
    g = np.asarray(grid_sizes, dtype=np.float64)
    s = np.asarray(scores, dtype=np.float64)
    if g.size == 1:
        return float(s[0])
    area = float(np.trapezoid(s, g))
    return area / float(g[-1] - g[0]) if normalised else area
