"""Exact placement on the candidate set: a mixed-integer program solved by HiGHS (scipy.optimize.milp).

Variables: ``x[t, e]`` binary, a sensor of model type t on element e; ``sum_e x[t, e]`` = the number
of slots of type t. Cells with identical visibility columns (over all (t, e)) and weight are merged
into groups g of weight W_g. For each group, ``y[g, p]`` in [0, 1] (p = 1..k) stands for "at least p
chosen sensors see the group", with

    sum_p y[g, p] <= sum_{(t, e) sees g} x[t, e]        (or, where most elements see g, the same
    sum_p y[g, p] + sum_{(t, e) misses g} x[t, e] <= k   row written over the sparser complement)

and the objective ``max sum_g W_g sum_p w_p y[g, p]`` with w_p = lob(p) - lob(p - 1). lob is concave,
so the w_p do not increase: the LP fills y[g, 1], y[g, 2], ... in order by itself and y stays
continuous (for a non-concave metric, e.g. binary with threshold > 1, y is binary with
y[g, p] >= y[g, p + 1]). Cells every element sees, or none does, are constants. Given integral x,
y is integral: the optimum is the exact cached %LO_k.

Separation: the conflict graph (pairs of elements closer than the separation) is covered by
cliques, grown greedily from each uncovered pair through common neighbours (on a square grid of
spacing s with separation 2s: the 2 x 2 blocks), and each clique gets ``sum x <= 1``: far fewer and
far stronger rows than one per pair (adding them lazily, round by round, proved much slower: every
round's relaxation clusters the sensors again). Dominated candidates are not pruned: that is only
valid without separation constraints.

The cached score ignores the other sensors' bodies, which can only hide cells, so the bound is also
an upper bound of the full score of any placement on the candidate set.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .base import Optimizer
from .cache import CoverageCache
from .space import SearchSpace

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class MILPConfig:
    """MILP settings."""

    time_limit: float = 60.0
    """Seconds (building included); at the limit the best answer, the bound and the gap are reported."""
    mip_rel_gap: float = 1e-6
    """Relative gap at which HiGHS calls an answer optimal."""
    presolve: bool = False
    """HiGHS presolve: off by default, it spends most of the time on these dense rows for little gain."""

    def __post_init__(self) -> None:
        if not (self.time_limit > 0 and math.isfinite(self.time_limit)):
            raise InputError(f"MILP time limit must be a positive number of seconds, got {self.time_limit}")


@dataclass(frozen=True, eq=False)
class Program:
    """The assembled MILP without separation rows."""

    c: np.ndarray
    """Objective (minimised): minus the weighted cell units."""
    rows: sp.csr_matrix
    """Coverage rows and type cardinality rows."""
    lower: np.ndarray
    """Row lower bounds."""
    upper: np.ndarray
    """Row upper bounds."""
    integrality: np.ndarray
    """1 for the binary x (and, for a non-concave metric, y), 0 for continuous y."""
    n_x: int
    """Number of x variables (T n)."""
    constant: float
    """Score of the always-seen cells."""
    scale: float
    """Score = -objective / scale + constant."""
    groups: int
    """Merged cell groups."""


def build_program(cache: CoverageCache) -> Program:
    """Assemble the coverage MILP of ``cache``'s space (see the module docstring)."""
    import scipy.sparse as sp  # imported where used: scipy.sparse costs 0.3-1 s of start-up
    space, k = cache.space, cache.k
    T, n = space.n_types, space.n
    n_x = T * n
    rows_bits = cache.bits[:n_x]  # (T n, W) uint64 over the kept cells
    vis = np.unpackbits(np.ascontiguousarray(rows_bits).view(np.uint8), axis=1, bitorder="little").astype(bool)
    valid_bits = np.flatnonzero(cache.bit_cells >= 0)
    vis = vis[:, valid_bits]  # (T n, C_kept): columns = kept cells
    bit_weight = np.repeat(cache.word_weight, 64)[valid_bits]
    # merge cells with the same column and weight
    cols = np.packbits(vis.T, axis=1)  # (C_kept, ceil(T n / 8))
    weight_class = np.unique(bit_weight, return_inverse=True)[1].astype(np.uint8).reshape(-1, 1)
    keyed = np.concatenate([weight_class, cols], axis=1) if len(cols) else cols
    _, first, inverse = np.unique(keyed, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    group_weight = np.bincount(inverse, weights=bit_weight, minlength=len(first))
    G = vis[:, first].T  # (g, T n) bool: who sees each group
    g = len(first)
    marg = cache.marginal
    concave = bool(np.all(np.diff(marg) <= 1e-15) and np.all(marg >= 0))
    # objective scaled so a cell of the unweighted grid counts 1
    scale = float(cache.cylinder.n_cells)
    n_y = g * k
    c = np.zeros(n_x + n_y)
    c[n_x:] = -(group_weight[:, None] * marg[None, :]).ravel() * scale
    seen = G.sum(axis=1)
    complement = seen > n_x / 2
    A_x = sp.csr_matrix(np.where(complement[:, None], ~G, G), dtype=np.float64)
    A_x = sp.diags(np.where(complement, 1.0, -1.0)) @ A_x
    A_y = sp.kron(sp.eye(g, format="csr"), sp.csr_matrix(np.ones((1, k))), format="csr")
    cover = sp.hstack([A_x, A_y], format="csr")
    cover_hi = np.where(complement, float(k), 0.0)
    blocks, lo, hi = [cover], [np.full(g, -np.inf)], [cover_hi]
    if not concave:  # y[g, p] >= y[g, p + 1]
        if k > 1:
            d = sp.kron(sp.eye(g), sp.diags([np.ones(k - 1), -np.ones(k - 1)], [0, 1], shape=(k - 1, k)))
            blocks.append(sp.hstack([sp.csr_matrix((d.shape[0], n_x)), d], format="csr"))
            lo.append(np.zeros(d.shape[0]))
            hi.append(np.full(d.shape[0], np.inf))
    card = sp.lil_matrix((T, n_x + n_y))
    counts = np.bincount(space.slot_type, minlength=T).astype(float)
    for t in range(T):
        card[t, t * n:(t + 1) * n] = 1.0
    blocks.append(card.tocsr())
    lo.append(counts)
    hi.append(counts)
    if T > 1:  # one sensor per element at most
        one = sp.hstack([sp.hstack([sp.eye(n)] * T), sp.csr_matrix((n, n_y))], format="csr")
        blocks.append(one)
        lo.append(np.full(n, -np.inf))
        hi.append(np.ones(n))
    A = sp.vstack(blocks, format="csr")
    integrality = np.concatenate([np.ones(n_x), np.full(n_y, 0.0 if concave else 1.0)])
    constant = float(cache._constant[k])
    return Program(c, A, np.concatenate(lo), np.concatenate(hi), integrality, n_x, constant, scale, g)


def clique_cover(space: SearchSpace) -> list[np.ndarray]:
    """Cliques of the conflict graph (elements closer than the separation) covering every conflicting pair.

    Greedy: each uncovered pair grows into a maximal clique through common neighbours, nearest first.
    """
    pairs = space.conflict_pairs()
    if len(pairs) == 0:
        return []
    neighbours: dict[int, set[int]] = {}
    for a, b in pairs:
        neighbours.setdefault(int(a), set()).add(int(b))
        neighbours.setdefault(int(b), set()).add(int(a))
    covered: set[tuple[int, int]] = set()
    cliques = []
    for a, b in sorted((int(min(p)), int(max(p))) for p in pairs):
        if (a, b) in covered:
            continue
        clique = [a, b]
        common = (neighbours[a] & neighbours[b])
        mid = (space.anchor[a] + space.anchor[b]) / 2
        for c in sorted(common, key=lambda e: (float(np.linalg.norm(space.anchor[e] - mid)), e)):
            if all(c in neighbours[m] for m in clique):
                clique.append(c)
        for i in range(len(clique)):
            for j in range(i + 1, len(clique)):
                covered.add((min(clique[i], clique[j]), max(clique[i], clique[j])))
        cliques.append(np.array(sorted(clique), dtype=np.int64))
    return cliques


def _clique_row(space: SearchSpace, clique: np.ndarray, n_cols: int) -> sp.csr_matrix:
    """sum x <= 1 over the clique's elements, for every model type."""
    import scipy.sparse as sp  # imported where used: scipy.sparse costs 0.3-1 s of start-up
    cols = np.concatenate([t * space.n + clique for t in range(space.n_types)])
    return sp.csr_matrix((np.ones(len(cols)), (np.zeros(len(cols), dtype=np.int64), cols)), shape=(1, n_cols))


class MILP(Optimizer):
    """Exact optimum of the cached objective on the candidate set (or answer, bound and gap at the time limit).

    ask() solves the program and proposes its answer; tell() records the answer's
    cached score. The bound is in ``self.bound``.
    """

    name = "milp"

    def __init__(self, space: SearchSpace, seed: int = 0, config: MILPConfig | None = None,
                 cache: CoverageCache | None = None):
        super().__init__(space, seed)
        if cache is None:
            raise InputError("the MILP needs the coverage cache")
        self.config = config or MILPConfig()
        self.cache = cache
        self.bound: dict = {}
        self.answer: np.ndarray | None = None
        self.stats: dict = {}

    def ask(self, max_batch: int) -> np.ndarray:
        if self.answer is not None:
            self.done = True
            return np.zeros((0, self.space.k), dtype=np.int64)
        self.answer = self.solve()
        return self.answer[None]

    def tell(self, sets: np.ndarray, scores: np.ndarray) -> None:
        super().tell(sets, scores)
        score = float(scores[0])
        upper = self.bound.get("upper")
        if upper is not None:
            upper = max(upper, score)  # rounding: a bound never below a known answer
            self.bound["upper"] = upper
            self.bound["gap"] = max(0.0, (upper - score) / upper) if upper > 0 else 0.0
        self.bound["score"] = score
        self.done = True

    # --- solving -----------------------------------------------------------------------------

    def _solve_once(self, prog: Program, extra_rows: list, time_left: float):
        import scipy.sparse as sp  # imported where used: scipy.sparse costs 0.3-1 s of start-up
        from scipy.optimize import Bounds, LinearConstraint, milp  # 1.3 s to import: only when the MILP runs

        A = prog.rows if not extra_rows else sp.vstack([prog.rows, *extra_rows], format="csr")
        lo = np.concatenate([prog.lower, np.full(len(extra_rows), -np.inf)])
        hi = np.concatenate([prog.upper, np.ones(len(extra_rows))])
        options = {"time_limit": max(time_left, 0.05), "mip_rel_gap": self.config.mip_rel_gap,
                   "presolve": self.config.presolve, "disp": False}
        res = milp(prog.c, constraints=[LinearConstraint(A, lo, hi)], integrality=prog.integrality,
                   bounds=Bounds(0.0, 1.0), options=options)
        return res

    def _decode(self, prog: Program, xvec: np.ndarray) -> np.ndarray:
        """x values -> (k,) elements in slot order."""
        space = self.space
        x = np.asarray(xvec[: prog.n_x]).reshape(space.n_types, space.n)
        out = np.full(space.k, -1, dtype=np.int64)
        for t in range(space.n_types):
            slots = np.flatnonzero(space.slot_type == t)
            chosen = np.argsort(-x[t], kind="stable")[: len(slots)]
            out[slots] = np.sort(chosen)
        return out

    def solve(self) -> np.ndarray:
        """Solve within the time limit; returns the answer (k,) and fills ``bound``."""
        t0 = time.perf_counter()
        cfg, space = self.config, self.space
        if self.cache.n_words == 0:  # every element sees the same cells: any placement is optimal
            answer = space.repair(np.zeros(space.k, dtype=np.int64))
            self.bound = {"upper": self.cache.score(answer), "optimal": True, "status": "optimal (constant objective)",
                          "mip_gap": 0.0, "seconds": time.perf_counter() - t0}
            return answer
        prog = build_program(self.cache)
        cliques = clique_cover(space)
        rows = [_clique_row(space, c, len(prog.c)) for c in cliques]
        t_build = time.perf_counter() - t0
        res = self._solve_once(prog, rows, cfg.time_limit - t_build)
        upper = None
        dual = getattr(res, "mip_dual_bound", None)
        if dual is not None and np.isfinite(dual):
            upper = -float(dual) / prog.scale + prog.constant
        answer, optimal = None, False
        if res.x is not None:
            answer = self._decode(prog, res.x)
            optimal = res.status == 0
            if optimal and upper is None:
                upper = -float(res.fun) / prog.scale + prog.constant
            if not space.feasible(answer[None])[0]:  # cannot happen with every conflict covered; be safe
                log.warning("MILP answer breaks the separation: repaired")
                answer, optimal = space.repair(answer), False
        status = "optimal" if optimal else ("time limit" if res.status == 1 else f"HiGHS: {res.message}")
        if answer is None:
            from .base import drive
            from .greedy import Greedy

            log.warning("MILP found no answer within %.1f s: reporting greedy's with the MILP bound", cfg.time_limit)
            answer = drive(Greedy(space, self.seed), self.cache).indices
            status += ", greedy answer"
        self.bound = {"upper": upper, "optimal": bool(optimal), "status": status,
                      "mip_gap": float(res.mip_gap) if getattr(res, "mip_gap", None) is not None else None,
                      "separation_cliques": len(cliques), "groups": prog.groups, "variables": len(prog.c),
                      "nonzeros": int(prog.rows.nnz), "build_seconds": t_build,
                      "seconds": time.perf_counter() - t0}
        return answer

    def extra(self) -> dict:
        return {"bound": dict(self.bound)}


__all__ = ["MILP", "MILPConfig", "Program", "build_program"]
