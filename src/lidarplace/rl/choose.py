"""``place``'s inference-time choice: a few policy samples, each fully evaluated, the best kept.

One pass is one forward pass of the policy on a fresh point sample of the vehicle, snapped and
fully evaluated (:func:`lidarplace.rl.policy.place`). The choice adds ``samples - 1`` more views of
the same vehicle (their forward passes batched into one):

* a fresh surface-point sample (another draw of the same seeded stream);
* the vehicle turned 180 degrees about z (the policy was trained on turned vehicles; its action
  is turned back, as the environment does);
* the vehicle mirrored in y (y -> -y; the action's y mirrored back).

Each view's placement is snapped and scored by the FULL evaluation (inter-sensor occlusion
included, as the policy's reward) and the highest score wins; view 0 is the one pass itself, so
the choice never scores below it. Views depend only on ``seed``: the same seed gives the same
answer. The result says what was done (one pass, or N samples + N evaluations) and its wall time.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

DEFAULT_SAMPLES = 8
"""Views ``place`` evaluates by default (measured in docs/experiments/generalisation.md)."""

VIEWS = ("sample", "turned", "mirrored", "turned+mirrored")
"""How a view shows the vehicle to the policy, cycled from view 1 on (view 0: the one pass)."""


@dataclass(frozen=True)
class View:
    """One look of the policy at the vehicle."""

    seed: tuple[int, ...]
    """Seed of the surface-point sample (numpy SeedSequence entropy)."""
    turned: bool
    """The vehicle shown turned 180 degrees about z (x, y -> -x, -y)."""
    mirrored: bool
    """The vehicle shown mirrored in y (y -> -y)."""

    def describe(self) -> str:
        how = [w for w, on in (("turned", self.turned), ("mirrored", self.mirrored)) if on]
        return "+".join(how) or "sample"


def views(seed: int, samples: int) -> list[View]:
    """The ``samples`` views of :func:`choose_placement`: view 0 is the one pass (the policy's own
    ``place`` with ``seed``), then fresh samples cycling through :data:`VIEWS`."""
    if samples < 1:
        raise InputError(f"--samples must be at least 1, got {samples}")
    out = [View((seed,), False, False)]
    for j in range(1, samples):
        kind = VIEWS[(j - 1) % len(VIEWS)]
        out.append(View((seed, j), "turned" in kind, "mirrored" in kind))
    return out


def _observation(vehicle, n_points: int, view: View) -> np.ndarray:
    from .env import observe, sort_points

    rng = np.random.default_rng(view.seed[0] if len(view.seed) == 1 else list(view.seed))
    points = observe(vehicle, n_points, rng)
    if not (view.turned or view.mirrored):
        return points
    points = np.array(points, copy=True)
    if view.turned:
        points[:, :2] *= -1
    if view.mirrored:
        points[:, 1] *= -1
    return sort_points(points)


def _unview(action: np.ndarray, view: View) -> np.ndarray:
    """The action for the vehicle as it stands (a placement-frame box of a centred vehicle turns
    and mirrors into itself, as the environment's turn assumes)."""
    a = np.array(action, dtype=np.float64, copy=True)
    if view.turned:
        a[:, :2] *= -1
    if view.mirrored:
        a[:, 1] *= -1
    return a


def choose_placement(agent, vehicle, env=None, seed: int = 0, samples: int | None = None,
                     lidar: str | None = None, climb: float | None = None) -> dict:
    """The best-scoring of ``samples`` policy views (module docstring); ``samples`` None: the default.

    Returns mounts, score, evaluation, env, ``one_pass_score`` (view 0's), ``samples``,
    ``evaluations`` (full evaluations done), ``chosen`` (which view won), and wall times in
    milliseconds: ``forward_ms`` (the one pass's forward pass), ``extra_ms`` (everything else after
    set-up: point samples, the other views' batched forward pass, snapping, every evaluation), ``setup_ms`` (the vehicle's search space and
    ray-cast scene, which one pass pays too) and ``wall_ms``.
    """
    from .policy import policy_env

    n = DEFAULT_SAMPLES if samples is None else int(samples)
    looks = views(seed, n)
    t_setup = time.perf_counter()
    env = env or policy_env(agent, vehicle, lidar, climb)
    env.search_space(0)
    evaluator = env.evaluator(0)
    evaluator.caster  # the ray-cast scene: built once per vehicle, one pass pays it too
    t0 = time.perf_counter()
    first = _observation(vehicle, agent.config.n_points, looks[0])
    t1 = time.perf_counter()
    actions = [agent.predict(first)]  # the one pass's own forward pass, exactly as ``place`` makes it
    t2 = time.perf_counter()
    if n > 1:  # the other views in one batched forward pass (counted as extra time)
        actions += list(agent.predict(np.stack([_observation(vehicle, agent.config.n_points, v) for v in looks[1:]])))
    best = None
    scores = []
    for i, look in enumerate(looks):
        mounts = env.mounts(0, _unview(actions[i], look))
        evaluation = evaluator.evaluate(mounts, check=False, occlude_bodies=True)
        scores.append(float(evaluation.score))
        if best is None or evaluation.score > best[0].score:  # ties: the earlier view (the one pass first)
            best = (evaluation, mounts, i)
    t3 = time.perf_counter()
    evaluation, mounts, chosen = best
    return {
        "mounts": mounts, "score": float(evaluation.score), "evaluation": evaluation, "env": env,
        "action": _unview(actions[chosen], looks[chosen]), "one_pass_score": scores[0], "scores": scores,
        "samples": n, "evaluations": n, "chosen": {"index": chosen, "view": looks[chosen].describe()},
        "method": "one pass" if n == 1 else f"{n} samples + {n} evaluations",
        "forward_ms": (t2 - t1) * 1e3, "extra_ms": ((t1 - t0) + (t3 - t2)) * 1e3,
        "setup_ms": (t0 - t_setup) * 1e3, "wall_ms": (t3 - t_setup) * 1e3,
    }


__all__ = ["DEFAULT_SAMPLES", "View", "VIEWS", "choose_placement", "views"]
