"""A whole optimisation run: search space, coverage cache, methods side by side, baselines, bound,
and the run directory that lets an interrupted run resume.

RUN_DIR holds ``config.json`` (written first), ``cache/coverage-<key>.npz`` (written as soon as it
is cast), ``methods/<method>.json`` (one checkpoint per finished method, keyed by a fingerprint of
everything its answer depends on) and, at the end, ``result.json``. Running the same command again
reuses the cache and skips the methods whose checkpoint matches.
"""

from __future__ import annotations

import hashlib
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from ..errors import InputError
from ..evaluate import Evaluator, MetricSpec
from ..occupancy import Cylinder
from ..runio import begin_run, read_json, to_json, vehicle_record, write_json_atomic, write_run
from ..vehicle import Vehicle, load_vehicle
from . import METHODS, default_budget, finish, full_evaluator, make_optimizer
from .base import Budget, drive
from .cache import CoverageCache
from .layouts import LAYOUTS, layout_indices
from .space import SearchSpace, SpaceConfig

log = logging.getLogger(__name__)


class Progress(Protocol):
    """What a run reports while it works (the CLI draws bars from it)."""

    def cache(self, done: int, total: int) -> None: ...
    def method(self, name: str, evaluations: int, seconds: float, best: float) -> None: ...
    def note(self, text: str) -> None: ...


@dataclass(frozen=True)
class RunConfig:
    """Everything an optimisation run depends on."""

    vehicle: str = "box"
    """Library name, ``box`` or mesh path."""
    import_options: dict = field(default_factory=dict)
    """Mesh import options (scale, units, up, forward) as given."""
    space: SpaceConfig = field(default_factory=SpaceConfig)
    """The search space."""
    methods: tuple[str, ...] = METHODS
    """Methods to run, in order."""
    budget: Budget | None = None
    """Budget of every method; None: each method's default (MILP: 60 s, greedy: until done, others: 20,000)."""
    seed: int = 0
    """Seed of every method."""
    cylinder: Cylinder = field(default_factory=Cylinder)
    """The test cylinder."""
    metric: MetricSpec = field(default_factory=MetricSpec)
    """How cells are scored."""
    backend: str = "auto"
    """Ray-cast back end."""
    layouts: tuple[str, ...] = LAYOUTS
    """Baseline layouts scored beside the methods."""
    options: dict = field(default_factory=dict)
    """Per-method settings: {method: {field: value}} (fields of the method's config)."""
    refine: int = 200
    """Full evaluations of the occlusion-aware refinement of the best answers (0: none)."""

    def __post_init__(self) -> None:
        methods = tuple(self.methods)
        if not methods:
            raise InputError("no method given")
        for m in methods:
            if m not in METHODS:
                raise InputError(f"unknown method {m!r}; known: {', '.join(METHODS)} or all")
        object.__setattr__(self, "methods", tuple(dict.fromkeys(methods)))
        for name in self.layouts:
            if name not in LAYOUTS:
                raise InputError(f"unknown layout {name!r}; known: {', '.join(LAYOUTS)}")
        for m in self.options:
            if m not in METHODS:
                raise InputError(f"options for unknown method {m!r}; known: {', '.join(METHODS)}")

    def budget_of(self, method: str) -> Budget:
        return self.budget or default_budget(method)

    def to_dict(self) -> dict:
        return {
            "command": "optimize",
            "vehicle": self.vehicle,
            "import": dict(self.import_options),
            "space": self.space.to_dict(),
            "methods": list(self.methods),
            "budget": self.budget.to_dict() if self.budget else None,
            "budgets": {m: self.budget_of(m).to_dict() for m in self.methods},
            "seed": self.seed,
            "cylinder": self.cylinder.to_dict(),
            "metric": self.metric.to_dict(),
            "backend": self.backend,
            "layouts": list(self.layouts),
            "options": {m: dict(o) for m, o in self.options.items()},
            "refine": self.refine,
        }


def _fingerprint(cache: CoverageCache, config: RunConfig, method: str) -> str:
    payload = {"cache": cache.key, "space": config.space.to_dict(), "metric": config.metric.to_dict(),
               "method": method, "budget": config.budget_of(method).to_dict(), "seed": config.seed,
               "options": config.options.get(method, {})}
    return hashlib.sha1(to_json(payload, indent=None).encode()).hexdigest()[:16]


def _method_entry(result) -> dict:
    d = result.to_dict()
    d["counts"] = result.counts.tolist() if result.counts is not None else None
    return d


def _with_gap(entry: dict, upper: float | None) -> dict:
    out = {k: v for k, v in entry.items() if k != "counts"}
    out["gap"] = None if upper is None or upper <= 0 else max(0.0, (upper - entry["score"]) / upper)
    return out


def run_optimize(config: RunConfig, out_dir: str | Path | None = None, vehicle: Vehicle | None = None,
                 progress: Progress | None = None) -> dict:
    """Run ``config`` (every method, the layouts, the bound) and return the result dict.

    out_dir : the run directory (config.json, cache, checkpoints, result.json); None: nothing written.
    vehicle : the vehicle, when already loaded.
    """
    t_start = time.perf_counter()
    out = Path(out_dir) if out_dir is not None else None
    vehicle = vehicle or load_vehicle(config.vehicle, **config.import_options)
    space = SearchSpace(vehicle, config.space)
    for m in config.methods:  # bad options fail before any ray is cast
        make_optimizer(space, m, config.seed, None if m != "milp" else _Placeholder(), config.options.get(m), config.budget_of(m))
    config_dict = config.to_dict()
    if out is not None:
        if out.exists() and not out.is_dir():
            raise InputError(f"--out {out}: exists and is not a directory")
        begin_run(out, config_dict)  # a result.json of other settings moves aside: the folder agrees with itself
    evaluator = Evaluator(vehicle, space.model_types[0], config.cylinder, config.metric, config.backend)
    cache_path = None
    if out is not None:
        from .cache import cache_key

        cache_path = out / "cache" / f"coverage-{cache_key(space, config.cylinder)}.npz"
    t0 = time.perf_counter()
    if progress is not None:
        progress.note(f"{space.n} candidates ({', '.join(f'{r} {c}' for r, c in space.describe()['per_region'].items())})")
    cache = CoverageCache.build(space, config.cylinder, config.metric, evaluator, cache_path,
                                progress.cache if progress is not None else None)
    t_cache = time.perf_counter() - t0
    full_ev = full_evaluator(space, cache, evaluator)

    entries: dict[str, dict] = {}
    timings = {"cache": t_cache, "methods": {}, "full_evaluations": 0.0}
    for m in config.methods:
        fp = _fingerprint(cache, config, m)
        ckpt = out / "methods" / f"{m}.json" if out is not None else None
        if ckpt is not None and ckpt.is_file():
            try:
                saved = read_json(ckpt)
                if saved.get("fingerprint") == fp:
                    entries[m] = saved["result"]
                    entries[m]["resumed"] = True
                    timings["methods"][m] = entries[m]["seconds"]
                    if progress is not None:
                        progress.note(f"{m}: finished before, reused ({ckpt})")
                    continue
            except (InputError, KeyError, TypeError) as exc:
                log.warning("%s: unusable checkpoint (%s); running %s again", ckpt, exc, m)
        budget = config.budget_of(m)
        opt = make_optimizer(space, m, config.seed, cache, config.options.get(m), budget)
        cb = (lambda e, s, b, _m=m: progress.method(_m, e, s, b)) if progress is not None else None
        result = drive(opt, cache, Budget() if m == "milp" else budget, cb)
        t1 = time.perf_counter()
        result = finish(result, space, full_ev)
        timings["full_evaluations"] += time.perf_counter() - t1
        entries[m] = _method_entry(result)
        timings["methods"][m] = result.seconds
        if ckpt is not None:
            write_json_atomic(ckpt, {"fingerprint": fp, "result": entries[m]})

    layouts = {}
    t1 = time.perf_counter()
    for name in config.layouts:
        idx = layout_indices(space, name)
        ev = full_ev.evaluate(space.mounts(idx), check=True)
        layouts[name] = {"score": cache.score(idx), "score_full": ev.score, "indices": [int(i) for i in idx],
                         "mounts": [mt.to_dict() for mt in ev.mounts]}
    timings["layouts"] = time.perf_counter() - t1

    bound = None
    if "milp" in entries:
        b = dict(entries["milp"].get("extra", {}).get("bound", {}))
        upper = b.get("upper")
        best_cached = max(e["score"] for e in entries.values())
        bound = {"upper": upper, "optimal": bool(b.get("optimal")), "gap":
                 None if upper is None else max(0.0, (upper - best_cached) / upper) if upper > 0 else 0.0,
                 "method": "milp", **{k: v for k, v in b.items() if k not in ("upper", "optimal", "gap", "score")}}
    upper = bound["upper"] if bound else None

    order = [m for m in METHODS if m in entries]
    best_m = max(order, key=lambda m: (entries[m]["score_full"], entries[m]["score"], -order.index(m)))
    best = dict(entries[best_m])
    best["method"] = best_m
    best.pop("history", None)
    refined = None
    if config.refine > 0:
        t1 = time.perf_counter()
        refined = _refine_best(space, cache, full_ev, entries, order, config.refine)
        timings["refine"] = time.perf_counter() - t1
        if refined is not None and refined["score_full"] > best["score_full"] + 1e-12:
            best = {k: v for k, v in refined.items()}
            best["method"] = f"refined {refined['from']}"
    timings["total"] = time.perf_counter() - t_start
    result = {
        "kind": "optimize",
        "vehicle": vehicle_record(vehicle, config.import_options),
        "k": space.k,
        "lidar": config_dict["space"]["lidar"],
        "lidars": [m.to_dict() for m in space.model_types],
        "space": space.describe(),
        "cylinder": config.cylinder.to_dict(),
        "metric": config.metric.to_dict(),
        "seed": config.seed,
        "cache": {**cache.describe(), "path": str(cache_path) if cache_path else None},
        "methods": {m: _with_gap(entries[m], upper) for m in order},
        "layouts": {n: {**v, "gap": None if not upper else max(0.0, (upper - v["score"]) / upper)} for n, v in layouts.items()},
        "bound": bound,
        "refined": {k: v for k, v in refined.items() if k != "counts"} if refined else None,
        "best": best,
        "score": best["score_full"],
        "score_cached": best["score"],
        "mounts": best["mounts"],
        "timings": timings,
    }
    if out is not None:
        write_run(out, config_dict, result)
    return result


def _refine_best(space, cache, evaluator, entries: dict, order: list, evaluations: int) -> dict | None:
    """Refine the answer of best full score (and the best cached one when it differs); the better result."""
    from .refine import RefineConfig, refine

    by_full = max(order, key=lambda m: entries[m]["score_full"])
    by_cached = max(order, key=lambda m: entries[m]["score"])
    starts = [by_full] + ([by_cached] if entries[by_cached]["indices"] != entries[by_full]["indices"] else [])
    best = None
    for m in starts:
        r = refine(space, cache, evaluator, np.array(entries[m]["indices"]), RefineConfig(evaluations=max(1, evaluations // len(starts))))
        entry = {"from": m, "score": r.score, "score_full": r.score_full, "start_full": r.start_full,
                 "indices": [int(i) for i in r.indices], "mounts": [mt.to_dict() for mt in r.evaluation.mounts],
                 "evaluations": r.evaluations, "seconds": r.seconds, "moves": r.moves,
                 "counts": r.evaluation.counts.tolist()}
        if best is None or entry["score_full"] > best["score_full"]:
            best = entry
    return best


class _Placeholder:
    """Stands in for the cache while the MILP's options are checked."""


__all__ = ["Progress", "RunConfig", "run_optimize"]
