"""One full evaluation of a placement: rays, wall cells, occlusion, counts and %LO_k."""

from __future__ import annotations

import logging
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .errors import InputError
from .lidar import LidarModel, Mount, get_lidar
from .occupancy import (
    MULTIRES_GRIDS,
    Cylinder,
    counts_from_visibility,
    multires_area,
    occupancy,
    sector_weights,
)
from .raycast import RayCaster, SensorPose, caster_for, enclosed
from .vehicle import Vehicle, load_vehicle

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class MetricSpec:
    """How cells are scored."""

    weighting: str = "base2"
    """base2 (Kim & Park, default), base4, linear or binary (Berens et al.)."""
    threshold: int = 1
    """For binary: a cell counts when at least this many sensors see it."""
    sectors: tuple[tuple[str, float], ...] = ()
    """Per-sector weights, e.g. (("front", 2.0),); sectors not named weigh 1."""
    normalisation: str = "weights"
    """weights (ours: a sector-weighted sum over the weights' sum; the multi-resolution area over the
    grid range, so both lie in [0, 1]) or cells (Berens et al.'s: over the cell count; the raw area)."""

    def to_dict(self) -> dict:
        d = {"weighting": self.weighting, "threshold": self.threshold, "sectors": dict(self.sectors)}
        if self.normalisation != "weights":  # only when asked: keeps the keys of earlier runs and caches
            d["normalisation"] = self.normalisation
        return d


@dataclass(frozen=True, eq=False)
class Evaluation:
    """The result of one evaluation."""

    score: float
    """%LO_k in [0, 1]."""
    k: int
    """Number of sensors."""
    counts: np.ndarray
    """(N_a, N_h) int32: sensors seeing each cell."""
    visibility: np.ndarray
    """(k, N_a, N_h) bool: the cells each sensor sees."""
    mounts: tuple[Mount, ...]
    """The placement, metres and degrees."""
    lidars: tuple[LidarModel, ...]
    """The model of each sensor."""
    cylinder: Cylinder
    """The test cylinder."""
    metric: MetricSpec
    """How cells were scored."""
    backend: str
    """Ray-cast back end used."""
    timings: dict = field(default_factory=dict)
    """Seconds spent: ``visibility``, ``score``, ``total``."""

    @property
    def per_sensor_coverage(self) -> np.ndarray:
        """(k,) float64: the fraction of cells each sensor sees."""
        return self.visibility.reshape(self.k, -1).mean(axis=1)

    @property
    def blind_fraction(self) -> float:
        """Fraction of cells no sensor sees."""
        return float((self.counts == 0).mean())

    def to_dict(self) -> dict:
        lidar_names = sorted({m.name for m in self.lidars})
        return {
            "score": self.score,
            "k": self.k,
            "grid": list(self.cylinder.shape),
            "mounts": [m.to_dict() for m in self.mounts],
            "lidar": lidar_names[0] if len(lidar_names) == 1 else [m.name for m in self.lidars],
            "lidars": [m.to_dict() for m in self.lidars],
            "cylinder": self.cylinder.to_dict(),
            "metric": self.metric.to_dict(),
            "per_sensor_coverage": [float(x) for x in self.per_sensor_coverage],
            "blind_fraction": self.blind_fraction,
            "backend": self.backend,
            "timings": dict(self.timings),
        }


def _as_models(lidar, k: int) -> tuple[LidarModel, ...]:
    if isinstance(lidar, (str, LidarModel)):
        return (get_lidar(lidar),) * k
    models = tuple(get_lidar(m) for m in lidar)
    if len(models) != k:
        raise InputError(f"{len(models)} LiDAR models given for {k} mounts")
    return models


class Evaluator:
    """Evaluations of many placements on one vehicle: holds its ray-cast scene.

    Picklable: the scene is rebuilt lazily in a worker process.
    """

    def __init__(
        self,
        vehicle: Vehicle | str,
        lidar: str | LidarModel | Sequence = "thesis",
        cylinder: Cylinder | None = None,
        metric: MetricSpec | None = None,
        backend: str = "auto",
    ):
        self.vehicle = load_vehicle(vehicle)
        self.lidar = lidar
        self.cylinder = cylinder or Cylinder()
        self.metric = metric or MetricSpec()
        self.backend = backend
        self._caster: RayCaster | None = None

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_caster"] = None
        return state

    @property
    def caster(self) -> RayCaster:
        if self._caster is None:
            self._caster = caster_for(self.vehicle, self.backend)
        return self._caster

    def check_mounts(self, mounts: Sequence[Mount]) -> None:
        """Raise InputError for a mount outside the cylinder or enclosed by the vehicle body."""
        for n, m in enumerate(mounts):
            if np.hypot(m.x, m.y) >= self.cylinder.radius:
                raise InputError(f"sensor {n + 1} at ({m.x:g}, {m.y:g}, {m.z:g}) is outside the test cylinder")
        inside = enclosed(self.caster, np.array([m.position for m in mounts]))
        for n in np.flatnonzero(inside):
            m = mounts[n]
            raise InputError(f"sensor {n + 1} at ({m.x:g}, {m.y:g}, {m.z:g}) is inside the vehicle {self.vehicle.name}")

    def visibility(self, mounts: Sequence[Mount], occlude_bodies: bool = True, cylinder: Cylinder | None = None) -> np.ndarray:
        """(k, N_a, N_h) bool for a placement (no checks, no scoring)."""
        models = _as_models(self.lidar, len(mounts))
        sensors = [SensorPose(md, mt) for md, mt in zip(models, mounts)]
        return self.caster.visibility(sensors, cylinder or self.cylinder, occlude_bodies)

    def single_visibility(self, mounts: Sequence[Mount], chunk: int = 32, progress=None) -> np.ndarray:
        """(n, N_a, N_h) bool: what each mount sees on its own (vehicle occlusion only).

        For coverage caches: mounts are cast ``chunk`` at a time so memory stays bounded
        (a chunk of 32 thesis sensors is 2.1M rays). ``progress(done, total)`` is called per chunk.
        """
        mounts = tuple(mounts)
        out = np.zeros((len(mounts), *self.cylinder.shape), dtype=bool)
        for start in range(0, len(mounts), chunk):
            part = mounts[start:start + chunk]
            out[start:start + len(part)] = self.visibility(part, occlude_bodies=False)
            if progress is not None:
                progress(start + len(part), len(mounts))
        return out

    def evaluate(self, mounts: Sequence[Mount], check: bool = True, occlude_bodies: bool = True) -> Evaluation:
        """Full evaluation of ``mounts`` (k >= 1)."""
        mounts = tuple(mounts)
        if not mounts:
            raise InputError("no sensor mounts given")
        models = _as_models(self.lidar, len(mounts))
        t0 = time.perf_counter()
        if check:
            self.check_mounts(mounts)
        t1 = time.perf_counter()
        vis = self.caster.visibility([SensorPose(md, mt) for md, mt in zip(models, mounts)], self.cylinder, occlude_bodies)
        t2 = time.perf_counter()
        counts = counts_from_visibility(vis)
        score = occupancy(
            counts, len(mounts), self.metric.weighting, self.metric.threshold,
            sector_weights(self.cylinder, dict(self.metric.sectors)), self.metric.normalisation,
        )
        t3 = time.perf_counter()
        return Evaluation(
            score=score, k=len(mounts), counts=counts, visibility=vis, mounts=mounts, lidars=models,
            cylinder=self.cylinder, metric=self.metric, backend=self.caster.backend,
            timings={"check": t1 - t0, "visibility": t2 - t1, "score": t3 - t2, "total": t3 - t0},
        )

    def multires(self, mounts: Sequence[Mount], grids: Sequence[int] = MULTIRES_GRIDS) -> dict:
        """Berens et al.'s multi-resolution score: %LO over azimuth grids with N_h = grid / 15,
        and the normalised area under that curve."""
        mounts = tuple(mounts)
        scores = []
        for g in grids:
            cyl = self.cylinder.with_grid(g, max(1, round(g / 15)))
            counts = counts_from_visibility(self.visibility(mounts, cylinder=cyl))
            scores.append(occupancy(counts, len(mounts), self.metric.weighting, self.metric.threshold,
                                    sector_weights(cyl, dict(self.metric.sectors)), self.metric.normalisation))
        area = multires_area(np.array(grids), np.array(scores), normalised=self.metric.normalisation == "weights")
        return {"grids": list(grids), "scores": scores, "area": area}


_EVALUATORS: "OrderedDict[tuple, Evaluator]" = OrderedDict()


def _evaluator_for(vehicle: Vehicle, lidar, cylinder, metric, backend) -> Evaluator:
    """A small LRU of evaluators so repeated ``evaluate`` calls reuse the ray-cast scene."""
    lidar_key = lidar if isinstance(lidar, (str, LidarModel)) else tuple(lidar)
    key = (vehicle.key, lidar_key, cylinder, metric, backend)
    ev = _EVALUATORS.pop(key, None)
    if ev is None:
        ev = Evaluator(vehicle, lidar, cylinder, metric, backend)
    _EVALUATORS[key] = ev
    while len(_EVALUATORS) > 4:
        _EVALUATORS.popitem(last=False)
    return ev


def evaluate(
    vehicle: Vehicle | str,
    mounts: Sequence[Mount | Sequence[float]],
    lidar: str | LidarModel | Sequence = "thesis",
    cylinder: Cylinder | None = None,
    *,
    weighting: str = "base2",
    threshold: int = 1,
    sectors: dict[str, float] | None = None,
    occlude_bodies: bool = True,
    check: bool = True,
    backend: str = "auto",
) -> Evaluation:
    """%LO_k of sensors at ``mounts`` on ``vehicle``.

    mounts : Mount objects or (x, y, z[, roll, pitch, yaw]) in metres and degrees.
    lidar : a preset name, a LidarModel, or one per mount.
    """
    vehicle = load_vehicle(vehicle)
    mounts = [m if isinstance(m, Mount) else Mount(*[float(v) for v in m]) for m in mounts]
    metric = MetricSpec(weighting, threshold, tuple(sorted((sectors or {}).items())))
    ev = _evaluator_for(vehicle, lidar, cylinder or Cylinder(), metric, backend)
    return ev.evaluate(mounts, check=check, occlude_bodies=occlude_bodies)
