"""The unrolled test cylinder: each cell coloured by how many sensors see it.

Azimuth phi = atan2(y, x) in degrees (0 front, 90 left, 180 back, 270 right) across, height up.
"""

from __future__ import annotations

import numpy as np

from ..evaluate import as_cell_counts as _as_counts
from .style import BLIND_COLOR, _new_figure, count_colors


def cylinder_figure(
    counts,
    k: int | None = None,
    height: float = 4.0,
    score: float | None = None,
    title: str | None = None,
    size: tuple[float, float] = (12.0, 4.0),
):
    """The test cylinder unrolled: each cell coloured by how many sensors see it, blind cells red and hatched.

    counts : (N_a, N_h) int, sensors seeing each cell (``Evaluation.counts``)
    k : sensors placed (colour scale goes to max(k, max count)); height : wall height, metres
    score : %LO_k for the title. Returns a Figure of ``size`` inches at :data:`DPI`.
    """
    from matplotlib.collections import PatchCollection
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    c = _as_counts(counts)
    n_a, n_h = c.shape
    top = int(max(c.max(), k or 0, 1))
    colors = count_colors(top)
    cmap = ListedColormap(colors)
    norm = BoundaryNorm(np.arange(-0.5, top + 1.5), cmap.N)
    fig = _new_figure(size)
    ax = fig.add_subplot()
    extent = (0.0, 360.0, 0.0, float(height))
    im = ax.imshow(c.T, origin="lower", extent=extent, aspect="auto", cmap=cmap, norm=norm, interpolation="nearest")
    blind = c == 0
    if blind.any():
        ax.add_collection(PatchCollection(_blind_runs(blind, height), facecolor="none", edgecolor="black",
                                          hatch="xxx", linewidth=0, alpha=0.6))
    for deg, name in ((0, "front"), (90, "left"), (180, "back"), (270, "right"), (360, "front")):
        ax.axvline(deg, color="white", lw=0.6, alpha=0.6)
        ax.text(deg, height * 1.01, name, ha="center", va="bottom", fontsize=8)
    ax.set_xlim(0, 360)
    ax.set_xticks(np.arange(0, 361, 30))
    ax.set_xlabel("azimuth phi = atan2(y, x) [deg]")
    ax.set_ylabel("height [m]")
    cbar = fig.colorbar(im, ax=ax, ticks=np.arange(top + 1), fraction=0.03, pad=0.01)
    cbar.set_label("sensors seeing the cell")
    blind_pct = 100.0 * blind.mean()
    head = title or "Unrolled test cylinder"
    detail = f"{n_a} x {n_h} cells, blind {blind_pct:.1f} %"
    if score is not None:
        detail = f"%LO_{k if k is not None else ''} = {score:.4f}, " + detail
    ax.set_title(f"{head}  ({detail})", fontsize=11, pad=14)
    ax.legend(handles=[Patch(facecolor=BLIND_COLOR, hatch="xx", label="blind (no sensor)")],
              loc="upper right", bbox_to_anchor=(1.0, -0.12), fontsize=8, frameon=False)
    return fig


def _blind_runs(blind: np.ndarray, height: float) -> list:
    """Rectangles (degrees x metres) over runs of blind cells along each row."""
    from matplotlib.patches import Rectangle

    n_a, n_h = blind.shape
    da, dz = 360.0 / n_a, float(height) / n_h
    rects = []
    for j in range(n_h):
        row = np.concatenate([[False], blind[:, j], [False]])
        edges = np.flatnonzero(np.diff(row.astype(np.int8)))
        for start, stop in zip(edges[::2], edges[1::2]):
            rects.append(Rectangle((start * da, j * dz), (stop - start) * da, dz))
    return rects

