"""A genetic algorithm in the manner of Berens et al.: a population of placements, crossover between
parents along the surface, mutation by moves to neighbouring candidates, and elitism.

Genome: the k elements of a placement. Each generation keeps the ``elite`` best placements as they
are and breeds the rest: two parents by tournament; with probability ``crossover_rate`` their sensors
are paired (each sensor of one parent with the nearest free sensor of the other, by optimal
assignment within each model type) and each child sensor lands on a point of the segment between
its two parents' sensors (blend with extension ``blend``, in the space's continuous coordinates),
snapped to the nearest candidate: a crossover along the surface. Mutation moves a sensor, with
probability ``mutation_rate``, to a random candidate within ``mutation_radius`` metres, and with
probability ``jump_rate`` to any candidate. Children that break the separation are repaired.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .base import Optimizer
from .space import SearchSpace


@dataclass(frozen=True)
class GAConfig:
    """Genetic algorithm settings."""

    population: int = 64
    """Placements per generation."""
    elite: int = 4
    """Best placements carried unchanged into the next generation."""
    tournament: int = 3
    """Tournament size of parent selection."""
    crossover_rate: float = 0.9
    """Probability that a child mixes two parents (else it copies one)."""
    blend: float = 0.25
    """Blend extension: a child sensor lies at a + t (b - a), t uniform in [-blend, 1 + blend]."""
    mutation_rate: float = 0.25
    """Per-sensor probability of a move to a neighbouring candidate."""
    mutation_radius: float = 0.3
    """Metres: how far a neighbouring move may go."""
    jump_rate: float = 0.02
    """Per-sensor probability of a move to any candidate."""

    def __post_init__(self) -> None:
        if self.population < 2 or not 0 <= self.elite < self.population or self.tournament < 1:
            raise InputError(f"GA: needs population >= 2, 0 <= elite < population, tournament >= 1; got {self}")
        for name in ("crossover_rate", "mutation_rate", "jump_rate"):
            if not 0 <= getattr(self, name) <= 1:
                raise InputError(f"GA: {name} must be in [0, 1]")


class GeneticAlgorithm(Optimizer):
    """Generational GA with elitism over element index genomes."""

    name = "ga"

    def __init__(self, space: SearchSpace, seed: int = 0, config: GAConfig | None = None):
        super().__init__(space, seed)
        self.config = config or GAConfig()
        self.population: np.ndarray | None = None
        """(P, k) int64: the current generation (after its scores are known)."""
        self.scores: np.ndarray | None = None
        self.generation = 0
        self._queue = space.random_solutions(self.rng, self.config.population)
        self._scored_sets: list[np.ndarray] = []
        self._scored: list[np.ndarray] = []
        self._neighbours: dict[int, np.ndarray] = {}

    def ask(self, max_batch: int) -> np.ndarray:
        if len(self._queue) == 0:
            self._queue = self._breed()
        part, self._queue = self._queue[:max_batch], self._queue[max_batch:]
        return part

    def tell(self, sets: np.ndarray, scores: np.ndarray) -> None:
        super().tell(sets, scores)
        self._scored_sets.append(np.asarray(sets))
        self._scored.append(np.asarray(scores, dtype=np.float64))
        if len(self._queue):
            return
        children = np.concatenate(self._scored_sets)
        child_scores = np.concatenate(self._scored)
        self._scored_sets, self._scored = [], []
        if self.population is None:
            self.population, self.scores = children, child_scores
        else:
            order = np.argsort(-self.scores, kind="stable")[: self.config.elite]
            self.population = np.concatenate([self.population[order], children])
            self.scores = np.concatenate([self.scores[order], child_scores])
        self.generation += 1

    # --- breeding ----------------------------------------------------------------------------

    def _select(self) -> np.ndarray:
        contenders = self.rng.integers(0, len(self.population), self.config.tournament)
        return self.population[contenders[np.argmax(self.scores[contenders])]]

    def _pair(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """b's sensors reordered so that b[i] is the sensor nearest a[i] (same model type)."""
        out = b.copy()
        anchor = self.space.anchor
        for t in range(self.space.n_types):
            slots = np.flatnonzero(self.space.slot_type == t)
            if len(slots) < 2:
                continue
            cost = np.linalg.norm(anchor[a[slots]][:, None] - anchor[b[slots]][None], axis=2)
            from scipy.optimize import linear_sum_assignment  # imported here: scipy.optimize costs 1.3 s

            _, cols = linear_sum_assignment(cost)
            out[slots] = b[slots][cols]
        return out

    def _crossover(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        b = self._pair(a, b)
        ua, ub = self.space.to_unit(a), self.space.to_unit(b)
        t = self.rng.uniform(-self.config.blend, 1 + self.config.blend, size=(self.space.k, 1))
        return self.space.to_indices(ua + t * (ub - ua))

    def _neighbourhood(self, e: int) -> np.ndarray:
        if e not in self._neighbours:
            near = self.space.within(self.space.anchor[e], self.config.mutation_radius)
            self._neighbours[e] = near[near != e]
        return self._neighbours[e]

    def _mutate(self, x: np.ndarray) -> np.ndarray:
        cfg = self.config
        x = x.copy()
        for i in range(self.space.k):
            r = self.rng.random()
            if r < cfg.jump_rate:
                x[i] = self.rng.integers(0, self.space.n)
            elif r < cfg.jump_rate + cfg.mutation_rate:
                near = self._neighbourhood(int(x[i]))
                if len(near):
                    x[i] = near[self.rng.integers(0, len(near))]
        return x

    def _breed(self) -> np.ndarray:
        cfg = self.config
        children = []
        for _ in range(cfg.population - cfg.elite):
            a = self._select()
            child = self._crossover(a, self._select()) if self.rng.random() < cfg.crossover_rate else a.copy()
            child = self._mutate(child)
            if not self.space.feasible(child[None])[0]:
                child = self.space.repair(child)
            children.append(child)
        return np.array(children, dtype=np.int64)

    def extra(self) -> dict:
        return {"generations": self.generation, "population": self.config.population, "elite": self.config.elite}


__all__ = ["GAConfig", "GeneticAlgorithm"]
