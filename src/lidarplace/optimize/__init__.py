"""Optimizers: where k sensors go on one vehicle, with a certificate of how good the answer is.

One search space (:class:`SearchSpace`), one coverage cache (:class:`CoverageCache`, every
candidate's view cast once, scores from bitsets) made body-aware (:class:`BodyCache`: the cells each
pair of sensors' bodies hide, computed lazily), and the classical methods side by side on that one
objective, each with a seed, a budget, a history and an ask/tell interface: random search, greedy
(+ 1-swap local search), a genetic algorithm after Berens et al., CMA-ES (pycma) on continuous
surface coordinates, and an exact MILP (HiGHS) with lazily generated pairwise shadow terms whose
bound caps the full score of every placement on the candidate set.

    space = SearchSpace("box", SpaceConfig(k=4, regions=("roof",)))
    result = optimize(space, "greedy", budget=20000, seed=0)
    result.score, result.score_full, result.mounts

A budget is evaluations (an int), seconds (a float), a :class:`Budget`, or text (``20000``, ``30s``).
Every answer is re-scored by a full evaluation (with the other sensors' bodies) before it is reported.
"""

from __future__ import annotations

from .base import Budget, MethodResult, Optimizer, drive
from .bodyaware import BodyCache, joint_shadows
from .cache import CoverageCache, cache_key
from .cmaes import CMAConfig, CMAES
from .genetic import GAConfig, GeneticAlgorithm
from .greedy import Greedy, GreedyConfig
from .methods import (
    DEFAULT_EVALUATIONS, DEFAULT_MILP_SECONDS, METHODS, as_budget, body_cache, default_budget, finish,
    full_evaluator, make_optimizer, method_config, optimize, submodular,
)
from .milp import MILP, MILPConfig
from .random_search import RandomConfig, RandomSearch
from .run import RunConfig, run_optimize
from .space import SearchSpace, SpaceConfig

__all__ = [
    "BodyCache", "Budget", "CMAConfig", "CMAES", "CoverageCache", "DEFAULT_EVALUATIONS", "DEFAULT_MILP_SECONDS",
    "GAConfig", "GeneticAlgorithm", "Greedy", "GreedyConfig", "METHODS", "MILP", "MILPConfig", "MethodResult",
    "Optimizer", "RandomConfig", "RandomSearch", "RunConfig", "SearchSpace", "SpaceConfig", "as_budget",
    "body_cache", "cache_key", "default_budget", "drive", "finish", "full_evaluator", "joint_shadows",
    "make_optimizer", "method_config", "optimize", "run_optimize", "submodular",
]
