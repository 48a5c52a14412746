"""The critic's Q over the surface against the true %LO (the original's Figure 4.2)."""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

import numpy as np

from ..errors import InputError
from .output import _figures_dir, save_figure
from .style import FORMATS
from .style import View, _extent, _new_figure, _set_view, _shaded_mesh, _visible


def critic_correlation(q_values, true_values) -> dict:
    """Pearson and Spearman correlation of the critic's Q with the true %LO over the same points.

    q_values, true_values : (n,) float64. Returns {"pearson", "spearman", "n"} (NaN when undefined).
    """
    from scipy.stats import pearsonr, spearmanr

    q = np.asarray(q_values, dtype=np.float64).reshape(-1)
    t = np.asarray(true_values, dtype=np.float64).reshape(-1)
    if q.shape != t.shape:
        raise InputError(f"{q.size} Q values but {t.size} true values")
    ok = np.isfinite(q) & np.isfinite(t)
    q, t = q[ok], t[ok]
    if q.size < 3 or np.ptp(q) == 0 or np.ptp(t) == 0:
        return {"pearson": float("nan"), "spearman": float("nan"), "n": int(q.size)}
    return {"pearson": float(pearsonr(q, t)[0]), "spearman": float(spearmanr(q, t)[0]), "n": int(q.size)}


def critic_figure(
    points,
    q_values,
    true_values,
    vertices=None,
    faces=None,
    normals=None,
    view: View = View("top", 90, -90),
    title: str | None = None,
    size: tuple[float, float] = (16.0, 5.0),
):
    """The critic's Q over the surface beside the true %LO, and Q against %LO with their correlation.

    points : (n, 3) metres; q_values, true_values : (n,) at those points (the action that puts the
    next sensor there). Each map has its own colour scale (Q is only meaningful up to an offset).
    """
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    q = np.asarray(q_values, dtype=np.float64).reshape(-1)
    t = np.asarray(true_values, dtype=np.float64).reshape(-1)
    if not (len(p) == len(q) == len(t)) or len(p) == 0:
        raise InputError(f"critic figure needs equal numbers of points, Q and true values: {len(p)}, {len(q)}, {len(t)}")
    corr = critic_correlation(q, t)
    nrm = None if normals is None else np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    fig = _new_figure(size)
    v = None if vertices is None else np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    f = None if faces is None else np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    lo, hi = _extent(p, v, margin=0.05)
    marker = max(4.0, min(30.0, 4000.0 / len(p)))
    for n, (vals, label) in enumerate(((q, "critic Q(s, a)"), (t, "true %LO"))):
        ax = fig.add_subplot(1, 3, n + 1, projection="3d")
        ax.computed_zorder = False
        if v is not None and f is not None and len(f):
            ax.add_collection3d(_shaded_mesh(v, f, view.eye, alpha=0.5))
        keep = _visible(nrm, view)
        norm = Normalize(float(np.nanmin(vals)), float(max(np.nanmax(vals), np.nanmin(vals) + 1e-9)))
        pv, vv = p[keep], vals[keep]
        order = np.argsort(pv @ view.eye)
        ax.scatter(pv[order, 0], pv[order, 1], pv[order, 2], c=vv[order], cmap="viridis", norm=norm, s=marker,
                   depthshade=False, edgecolors="none")
        _set_view(ax, View(label, view.elev, view.azim), lo, hi)
        fig.colorbar(ScalarMappable(norm=norm, cmap="viridis"), ax=ax, fraction=0.04, pad=0.02, shrink=0.8)
    ax = fig.add_subplot(1, 3, 3)
    ax.scatter(t, q, s=8, alpha=0.6, c="#1f77b4", edgecolors="none")
    if np.isfinite(corr["pearson"]):
        slope, intercept = np.polyfit(t, q, 1)
        xs = np.array([np.nanmin(t), np.nanmax(t)])
        ax.plot(xs, slope * xs + intercept, color="black", lw=1)
    ax.set_xlabel("true %LO")
    ax.set_ylabel("critic Q")
    ax.set_title(f"Pearson r = {corr['pearson']:.3f}, Spearman rho = {corr['spearman']:.3f} (n = {corr['n']})", fontsize=10)
    ax.grid(alpha=0.3)
    fig.suptitle(title or "Critic's Q over the surface against the true %LO", fontsize=12)
    return fig



def critic_figures(points, q_values, true_values, out_dir: str | Path, vertices=None, faces=None, normals=None,
                   stem: str = "critic", formats: Iterable[str] = FORMATS) -> dict:
    """Write :func:`critic_figure` to ``out_dir/figures/<stem>.*``; returns {"paths", "pearson", "spearman", "n"}."""
    fig = critic_figure(points, q_values, true_values, vertices, faces, normals)
    paths = save_figure(fig, _figures_dir(out_dir), stem, tuple(formats))
    return {"paths": paths, **critic_correlation(q_values, true_values)}
