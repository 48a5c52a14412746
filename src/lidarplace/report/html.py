"""The offline HTML report of a run: one self-contained file built from ``result.json`` alone.

It holds an interactive Plotly 3D view (vehicle preview mesh, sensors, the test cylinder's cells
coloured by sensor count, and the one-more-sensor heatmap when ``figures/next_sensor.json`` is
there), the figures (base64 PNG: those drawn from result.json, then any others in
``RUN_DIR/figures/``), and tables of the run and its configuration. plotly.js is inlined, so the
file works without a network.
"""

from __future__ import annotations

import base64
import html
import logging
import math
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from ..errors import InputError
from . import figures as F
from . import runs

log = logging.getLogger(__name__)

SCENE_DIV = "scene3d"
"""id of the 3D view's element; it gets ``data-ready="1"`` once Plotly has drawn it."""
MAX_EXTRA_IMAGE_BYTES = 8_000_000
"""Figure files in RUN_DIR/figures above this are linked by name rather than embedded."""
_BIG_KEYS = {"counts", "visibility", "preview", "history", "curve", "versions", "path", "positions", "critic",
             "chosen_positions", "mount_path", "lidars"}
"""Result keys that get their own section (or are too big) rather than a row of the summary."""

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 0; color: #1d232b; background: #f6f7f9; }
header { background: #1d3557; color: white; padding: 18px 28px; }
header h1 { margin: 0 0 4px 0; font-size: 22px; }
header p { margin: 0; opacity: 0.85; }
main { padding: 8px 28px 40px 28px; max-width: 1320px; }
section { background: white; border-radius: 6px; padding: 14px 20px; margin: 16px 0; box-shadow: 0 1px 3px rgba(0,0,0,0.08); }
h2 { font-size: 18px; margin: 4px 0 12px 0; }
table { border-collapse: collapse; font-size: 13px; margin: 6px 0 12px 0; }
th, td { border-bottom: 1px solid #e3e6ea; padding: 4px 10px; text-align: left; vertical-align: top; }
th { background: #f0f2f5; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
figure { margin: 10px 0 22px 0; }
figure img { max-width: 100%; border: 1px solid #e3e6ea; }
figcaption { font-size: 13px; color: #555; margin-top: 4px; }
.note { color: #8a5a00; font-size: 13px; }
#scene3d { width: 100%; height: 720px; }
code { font-size: 12px; }
"""


# --- small helpers ------------------------------------------------------------------------

def _esc(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _fmt(v: Any) -> str:
    if isinstance(v, bool) or v is None:
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        return f"{v:.6g}"
    if isinstance(v, (list, tuple)):
        if len(v) <= 12 and all(isinstance(x, (int, float, str, bool)) or x is None for x in v):
            return ", ".join(_fmt(x) for x in v)
        return f"[{len(v)} items]"
    if isinstance(v, Mapping):
        return f"{{{len(v)} entries}}"
    return str(v)


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def flatten(d: Mapping, prefix: str = "", skip: Iterable[str] = (), depth: int = 3) -> list[tuple[str, Any]]:
    """(dotted key, value) rows of a nested mapping: scalars and short lists; deeper or bigger
    entries stay one row each (rendered as a count)."""
    rows: list[tuple[str, Any]] = []
    skip = set(skip)
    for k, v in d.items():
        if k in skip:
            continue
        key = f"{prefix}{k}"
        if isinstance(v, Mapping) and depth > 1 and v:
            rows.extend(flatten(v, key + ".", skip, depth - 1))
        else:
            rows.append((key, v))
    return rows


def _table(header: list[str], rows: list[list[Any]]) -> str:
    head = "".join(f"<th>{_esc(h)}</th>" for h in header)
    body = []
    for row in rows:
        cells = "".join(f'<td class="num">{_esc(_fmt(c))}</td>' if _is_num(c) else f"<td>{_esc(_fmt(c))}</td>" for c in row)
        body.append(f"<tr>{cells}</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _kv_table(rows: list[tuple[str, Any]]) -> str:
    return _table(["key", "value"], [[k, v] for k, v in rows])


def _section(title: str, body: str, section_id: str = "") -> str:
    sid = f' id="{_esc(section_id)}"' if section_id else ""
    return f"<section{sid}><h2>{_esc(title)}</h2>{body}</section>"


def _img(data: bytes, mime: str, caption: str, name: str) -> str:
    b64 = base64.b64encode(data).decode("ascii")
    return (f'<figure data-figure="{_esc(name)}"><img alt="{_esc(caption)}" src="data:{mime};base64,{b64}">'
            f"<figcaption>{_esc(caption)}</figcaption></figure>")


def _best(result: Mapping) -> Mapping:
    best = result.get("best")
    return best if isinstance(best, Mapping) else {}


def _counts(result: Mapping) -> np.ndarray | None:
    for src in (result, _best(result)):
        c = src.get("counts")
        if c is not None:
            try:
                arr = np.asarray(c)
            except (ValueError, TypeError):  # ragged lists
                continue
            if arr.ndim == 2 and arr.size and np.issubdtype(arr.dtype, np.number) and (arr >= 0).all():
                return arr.astype(np.int64)
    return None


def _mounts(result: Mapping) -> list:
    for src in (result, _best(result)):
        m = src.get("mounts")
        if isinstance(m, list) and m:
            return m
    return []


def _score_and_k(result: Mapping) -> tuple[float | None, int | None]:
    best = _best(result)
    score = result.get("score", best.get("score_full", best.get("score")))
    k = result.get("k")
    if not isinstance(k, int):
        k = len(_mounts(result)) or None
    return (float(score) if _is_num(score) else None), k


# --- the 3D view --------------------------------------------------------------------------

def _discrete_colorscale(colors: list[str]) -> list[list]:
    """A Plotly colorscale showing colour n on [n - 0.5, n + 0.5] for cmin = -0.5, cmax = len - 0.5."""
    n = len(colors)
    scale = []
    for i, c in enumerate(colors):
        scale.append([i / n, c])
        scale.append([(i + 1) / n, c])
    return scale


def cylinder_mesh(radius: float, height: float, counts: np.ndarray) -> dict:
    """Wall cells as triangles: {"x","y","z" (V,), "i","j","k" (2 N_a N_h,), "intensity" per triangle}."""
    n_a, n_h = counts.shape
    phi = np.arange(n_a + 1) * 2 * np.pi / n_a
    z = np.arange(n_h + 1) * height / n_h
    pp, zz = np.meshgrid(phi, z, indexing="ij")  # (n_a + 1, n_h + 1)
    idx = np.arange((n_a + 1) * (n_h + 1)).reshape(n_a + 1, n_h + 1)
    v00, v10, v11, v01 = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    tri_i = np.stack([v00, v00], axis=-1).reshape(-1)
    tri_j = np.stack([v10, v11], axis=-1).reshape(-1)
    tri_k = np.stack([v11, v01], axis=-1).reshape(-1)
    return {
        "x": np.round(radius * np.cos(pp).reshape(-1), 4), "y": np.round(radius * np.sin(pp).reshape(-1), 4),
        "z": np.round(zz.reshape(-1), 4), "i": tri_i, "j": tri_j, "k": tri_k,
        "intensity": np.repeat(counts.reshape(-1), 2),
    }


def _next_sensor_data(run_dir: Path | None) -> dict | None:
    if run_dir is None:
        return None
    path = run_dir / "figures" / "next_sensor.json"
    if not path.is_file():
        return None
    from ..runio import read_json

    try:
        data = read_json(path)
        pos = np.asarray(data["positions"], dtype=np.float64).reshape(-1, 3)
        values = np.asarray(data["values"], dtype=np.float64).reshape(-1)
        if len(pos) != len(values) or not len(pos):
            raise ValueError("positions and values differ in length")
    except (InputError, KeyError, TypeError, ValueError) as exc:
        log.warning("%s: not used (%s)", path, exc)
        return None
    return {"positions": pos, "values": values, "k_placed": data.get("k_placed")}


def scene_3d(result: Mapping, run_dir: Path | None = None):
    """The interactive Plotly figure of the run, or None when it has neither vehicle nor sensors."""
    import plotly.graph_objects as go

    verts, faces = F.preview_mesh(result)
    pos = F.mount_positions(_mounts(result))
    if verts is None and not len(pos):
        return None
    radius, height = F.cylinder_size(result)
    fig = go.Figure()
    if verts is not None:
        fig.add_trace(go.Mesh3d(
            x=verts[:, 0], y=verts[:, 1], z=verts[:, 2], i=faces[:, 0], j=faces[:, 1], k=faces[:, 2],
            color="#b8bcc6", flatshading=True, name="vehicle", showlegend=True, hoverinfo="name",
            lighting={"ambient": 0.7, "diffuse": 0.45, "specular": 0.05}, lightposition={"x": 100, "y": 50, "z": 200}))
    counts = _counts(result)
    if counts is not None:
        top = int(max(counts.max(), len(pos), 1))
        colors = F.count_colors(top)
        mesh = cylinder_mesh(radius, height, counts)
        fig.add_trace(go.Mesh3d(
            **mesh, intensitymode="cell", colorscale=_discrete_colorscale(colors), cmin=-0.5, cmax=top + 0.5,
            opacity=0.55, name="test cylinder (sensors per cell)", showlegend=True, flatshading=True,
            colorbar={"title": {"text": "sensors"}, "tickvals": list(range(top + 1)), "len": 0.6},
            hovertemplate="sensors: %{intensity}<extra>cylinder</extra>"))
    else:
        mesh = cylinder_mesh(radius, height, np.zeros((72, 4), dtype=np.int64))
        mesh.pop("intensity")
        fig.add_trace(go.Mesh3d(**mesh, color="#9db4d0", opacity=0.15, name="test cylinder", showlegend=True, hoverinfo="skip"))
    if len(pos):
        fig.add_trace(go.Scatter3d(
            x=pos[:, 0], y=pos[:, 1], z=pos[:, 2], mode="markers+text", text=[str(n) for n in range(1, len(pos) + 1)],
            textposition="top center", name="sensors",
            marker={"size": 6, "color": F.SENSOR_COLOR, "line": {"color": "black", "width": 1}},
            hovertemplate="sensor %{text}<br>x %{x:.3f} y %{y:.3f} z %{z:.3f} m<extra></extra>"))
    heat = _next_sensor_data(run_dir)
    if heat is not None:
        p, v = heat["positions"], heat["values"]
        fig.add_trace(go.Scatter3d(
            x=p[:, 0], y=p[:, 1], z=p[:, 2], mode="markers", name="%LO with one more sensor here", visible="legendonly",
            marker={"size": 3, "color": v, "colorscale": "Viridis", "colorbar": {"title": {"text": "%LO"}, "x": -0.02, "len": 0.6}},
            hovertemplate="%{marker.color:.4f}<extra>one more sensor</extra>"))
    close = 0.9 * max(float(np.abs(verts).max()) if verts is not None else 0.0,
                      float(np.abs(pos).max()) if len(pos) else 0.0, 1.0) / radius
    cameras = {
        "overview": {"eye": {"x": 1.2, "y": 1.2, "z": 0.75}},
        "vehicle": {"eye": {"x": 1.3 * close, "y": 1.3 * close, "z": 0.35 + 0.6 * close}},
        "top": {"eye": {"x": 0, "y": 0, "z": 1.2}, "up": {"x": 0, "y": 1, "z": 0}},
        "front": {"eye": {"x": 1.2, "y": 0, "z": 0.15}},
        "left side": {"eye": {"x": 0, "y": 1.2, "z": 0.15}},
    }
    buttons = [{"label": name, "method": "relayout",
                "args": [{"scene.camera": {"center": {"x": 0, "y": 0, "z": 0}, "up": {"x": 0, "y": 0, "z": 1}, **cam}}]}
               for name, cam in cameras.items()]
    fig.update_layout(
        scene={"aspectmode": "data", "xaxis": {"title": {"text": "x [m] (forward)"}}, "yaxis": {"title": {"text": "y [m] (left)"}},
               "zaxis": {"title": {"text": "z [m]"}}, "camera": {"eye": cameras["overview"]["eye"]}},
        margin={"l": 0, "r": 0, "t": 30, "b": 0}, legend={"x": 0.01, "y": 0.99, "bgcolor": "rgba(255,255,255,0.7)"},
        updatemenus=[{"type": "buttons", "direction": "right", "x": 0.99, "xanchor": "right", "y": 1.0, "buttons": buttons}],
        paper_bgcolor="white",
    )
    return fig


def _scene_html(fig) -> str:
    return fig.to_html(
        include_plotlyjs=False, full_html=False, div_id=SCENE_DIV, default_height="720px",
        config={"displaylogo": False, "responsive": True},
        post_script=f"document.getElementById('{SCENE_DIV}').setAttribute('data-ready', '1');",
    )


# --- figures from result.json --------------------------------------------------------------

def result_figures(result: Mapping, run_dir: Path | None = None) -> tuple[list[tuple[str, str, bytes]], list[str]]:
    """Figures drawn from ``result`` itself: ([(name, caption, PNG bytes)], [notes on figures not drawn])."""
    made: list[tuple[str, str, bytes]] = []
    notes: list[str] = []
    radius, height = F.cylinder_size(result)
    score, k = _score_and_k(result)
    verts, faces = F.preview_mesh(result)

    def attempt(name: str, caption: str, build) -> None:
        try:
            fig = build()
        except (InputError, ValueError, TypeError, KeyError, IndexError) as exc:
            notes.append(f"{name}: not drawn ({exc})")
            log.warning("report figure %s not drawn: %s", name, exc)
            return
        made.append((name, caption, F.figure_bytes(fig, "png")))

    counts = _counts(result)
    if counts is None and (result.get("counts") is not None or _best(result).get("counts") is not None):
        notes.append("cylinder: not drawn (counts in result.json are not an (N_a, N_h) grid of sensor counts)")
    if counts is not None:
        attempt("cylinder", "The test cylinder unrolled: sensors seeing each cell; blind cells red and hatched.",
                lambda: F.cylinder_figure(counts, k, height, score))
    histories = F.optimizer_histories(result)
    if histories:
        attempt("optimizers", "Best score found against evaluations and against time, per method.",
                lambda: F.optimizer_progress_figure(histories, F.find_bound(result)))
    if result.get("curve"):
        attempt("training", "Training curves (raw and moving average).", lambda: F.training_curves_figure(result["curve"]))
    path = next((result[key] for key in F.PATH_KEYS if result.get(key)), None)
    if path is not None:
        attempt("path", "Positions chosen during training.", lambda: F.position_path_figure(F.path_array(path), verts, faces))
    critic = result.get("critic")
    if isinstance(critic, Mapping) and critic.get("q") is not None:
        attempt("critic", "The critic's Q over the surface beside the true %LO.",
                lambda: F.critic_figure(critic.get("points") or critic.get("positions"), critic["q"],
                                        critic.get("true") or critic.get("lo"), verts, faces, critic.get("normals")))
    return made, notes


_CAPTIONS = {
    "cylinder": "The test cylinder unrolled: sensors seeing each cell; blind cells red and hatched.",
    "scene": "The vehicle, its sensors and the test cylinder from several viewpoints.",
    "next_sensor": "%LO reached by adding one more sensor at each surface point, given the sensors placed.",
    "optimizers": "Best score found against evaluations and against time, per method.",
    "training": "Training curves.",
    "path": "Positions chosen during training.",
    "critic": "The critic's Q over the surface beside the true %LO.",
    "q_grid": "Critic Q against the true %LO over a grid of positions (Pearson and Spearman in its title).",
    "action_path": "Placements chosen during training, top and side views (one point per step).",
    "experiment": "The experiment's figure.",
}


def file_figures(run_dir: Path | None, skip: set[str]) -> tuple[list[tuple[str, str, bytes, str]], list[str]]:
    """Figures already written in RUN_DIR/figures (PNG, else SVG), except the names in ``skip``."""
    if run_dir is None or not (run_dir / "figures").is_dir():
        return [], []
    out, notes = [], []
    files = sorted((run_dir / "figures").iterdir())
    stems = sorted({p.stem for p in files if p.suffix in (".png", ".svg")} - skip)
    for stem in stems:
        png, svg = run_dir / "figures" / f"{stem}.png", run_dir / "figures" / f"{stem}.svg"
        path, mime = (png, "image/png") if png.is_file() else (svg, "image/svg+xml")
        if path.stat().st_size > MAX_EXTRA_IMAGE_BYTES:
            notes.append(f"{path.name}: {path.stat().st_size / 1e6:.1f} MB, not embedded (see the file beside this report)")
            continue
        out.append((stem, _CAPTIONS.get(stem, stem.replace("_", " ")), path.read_bytes(), mime))
    return out, notes


# --- tables ---------------------------------------------------------------------------------

def _mount_table(result: Mapping) -> str:
    mounts = _mounts(result)
    if not mounts:
        return ""
    coverage = result.get("per_sensor_coverage") or _best(result).get("per_sensor_coverage") or []
    rows = []
    for n, m in enumerate(mounts):
        if isinstance(m, Mapping):
            vals = [m.get(key, 0.0) for key in ("x", "y", "z", "roll", "pitch", "yaw")]
        else:
            vals = (list(m) + [0.0] * 6)[:6]
        seen = f"{100 * coverage[n]:.1f} %" if n < len(coverage) and _is_num(coverage[n]) else ""
        rows.append([n + 1, *[round(float(v), 4) for v in vals], seen])
    return _table(["sensor", "x [m]", "y [m]", "z [m]", "roll [deg]", "pitch [deg]", "yaw [deg]", "cells seen alone"], rows)


def _methods_table(result: Mapping) -> str:
    methods = result.get("methods")
    items = methods.items() if isinstance(methods, Mapping) else (
        [(m.get("name") or m.get("method") or str(n), m) for n, m in enumerate(methods) if isinstance(m, Mapping)]
        if isinstance(methods, list) else [])
    rows = []
    for name, m in items:
        if not isinstance(m, Mapping):
            continue
        rows.append([name, m.get("score"), m.get("score_full"), m.get("evaluations"), m.get("seconds"),
                     len(m.get("mounts") or []) or ""])
    if not rows:
        return ""
    return _table(["method", "score", "score (full evaluation)", "evaluations", "seconds", "sensors"], rows)


def _curve_table(result: Mapping) -> str:
    if not result.get("curve"):
        return ""
    try:
        x_name, x, series = F.curve_columns(result["curve"])
    except InputError:
        return ""
    rows = []
    for name, y in series.items():
        ok = np.isfinite(y)
        if ok.any():
            rows.append([name, float(y[ok][-1]), float(np.nanmax(y)), float(np.nanmin(y)), int(ok.sum())])
    return _table(["series", "last", "max", "min", f"points ({x_name})"], rows)


def _summary_rows(result: Mapping) -> list[tuple[str, Any]]:
    rows = flatten(result, skip=_BIG_KEYS | {"methods", "best", "mounts", "per_sensor_coverage", "cylinder", "vehicle"})
    veh = result.get("vehicle")
    if isinstance(veh, Mapping):
        rows += [(f"vehicle.{k}", v) for k, v in flatten(veh, skip={"preview"})]
    cyl = result.get("cylinder")
    if isinstance(cyl, Mapping):
        rows += [(f"cylinder.{k}", v) for k, v in cyl.items() if not isinstance(v, (Mapping, list)) or k == "grid"]
    best = _best(result)
    if best:
        rows += [(f"best.{k}", v) for k, v in flatten(best, skip=_BIG_KEYS | {"mounts"})]
    return rows


# --- the page -------------------------------------------------------------------------------

def render_report(result: Mapping, config: Mapping | None = None, run_dir: str | Path | None = None) -> str:
    """The report's HTML (str) for a result.json dict, its config.json dict and where they live."""
    from plotly.offline import get_plotlyjs

    if not isinstance(result, Mapping):
        raise InputError("result.json must hold a JSON object")
    run_dir = Path(run_dir) if run_dir is not None else None
    kind = str(result.get("kind", "run"))
    raw, result = result, runs.view(result)
    veh = result.get("vehicle") if isinstance(result.get("vehicle"), Mapping) else {}
    score, k = _score_and_k(result)
    title = runs.title(raw, kind, veh, run_dir)
    subtitle = []
    if score is not None:
        subtitle.append(f"%LO_{k if k else ''} = {score:.5f}")
    if k:
        subtitle.append(f"{k} sensor{'s' if k != 1 else ''}")
    if result.get("lidar"):
        subtitle.append(f"LiDAR {_fmt(result['lidar'])}")
    if run_dir is not None:
        subtitle.append(f"run {run_dir.name}")

    parts = [f"<header><h1>{_esc(title)}</h1><p>{_esc(' · '.join(subtitle))}</p></header><main>"]
    scene = None
    try:
        scene = scene_3d(result, run_dir)
    except (InputError, ValueError, TypeError, KeyError, IndexError) as exc:
        log.warning("3D view not drawn: %s", exc)
        parts.append(_section("3D view", f'<p class="note">not drawn: {_esc(exc)}</p>'))
    if scene is not None:
        help_text = ("Drag to rotate, scroll to zoom, click a legend entry to hide it; the buttons set the viewpoint. "
                     "Cylinder cells are coloured by how many sensors see them (red: blind).")
        parts.append(_section("3D view", f'<p class="note" style="color:#555">{_esc(help_text)}</p>{_scene_html(scene)}', "view3d"))
    for title_, table, sid in (("Sensors", _mount_table(result), "sensors"), ("Optimizers", _methods_table(result), "optimizers"),
                               ("Training", _curve_table(result), "training")):
        if table:
            parts.append(_section(title_, table, sid))

    parts += _run_sections(raw)
    made, notes = result_figures(result, run_dir)
    more, more_notes = runs.run_figures(raw, run_dir)
    made += more
    notes += more_notes
    figs = [_img(data, "image/png", caption, name) for name, caption, data in made]
    extra, extra_notes = file_figures(run_dir, {name for name, _, _ in made})
    figs += [_img(data, mime, caption, name) for name, caption, data, mime in extra]
    notes += extra_notes
    body = "".join(figs) + "".join(f'<p class="note">{_esc(n)}</p>' for n in notes)
    if body:
        parts.append(_section("Figures", body, "figures"))
    if kind in ("train", "experiment"):
        # the raw key/value dump last, folded: the sections above say what matters
        parts.append(_section("Summary of result.json", "<details><summary>all entries of result.json</summary>"
                              f"{_kv_table(_summary_rows(raw))}</details>", "summary"))
    else:
        parts.append(_section("Summary of result.json", _kv_table(_summary_rows(result)), "summary"))

    if config:
        parts.append(_section("Configuration (config.json)", _kv_table(flatten(config, depth=4)), "config"))
    if isinstance(result.get("versions"), Mapping):
        parts.append(_section("Versions", _kv_table(list(result["versions"].items())), "versions"))
    parts.append("</main>")

    # plotly.js goes in once, inline: the page must work offline.
    script = f"<script>{get_plotlyjs()}</script>" if scene is not None else ""
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\"><title>{_esc(title)}</title>"
            f"<style>{_CSS}</style>{script}</head><body>{''.join(parts)}</body></html>\n")


def _run_sections(result: Mapping) -> list[str]:
    """The sections of train and experiment runs (:mod:`lidarplace.report.runs`) as HTML."""
    out = []
    for n, (title, header, rows, notes) in enumerate(runs.run_tables(result)):
        note = "".join(f'<p class="note" style="color:#555">{_esc(line)}</p>' for line in notes)
        out.append(_section(title, _table(header, rows) + note, f"table{n + 1}"))
    return out


def write_report(run_dir: str | Path, out: str | Path | None = None) -> Path:
    """Read RUN_DIR/result.json (and config.json when there) and write the report to ``out``
    (default RUN_DIR/report.html) atomically; returns its path."""
    from ..runio import read_json, read_result, write_text_atomic

    run_dir = Path(run_dir)
    result = read_result(run_dir)
    base = run_dir if run_dir.is_dir() else run_dir.parent
    config = None
    if (base / "config.json").is_file():
        try:
            config = read_json(base / "config.json")
        except InputError as exc:
            log.warning("%s", exc)
    target = Path(out) if out is not None else base / "report.html"
    if target.is_dir():
        raise InputError(f"--out {target}: is a directory; give a file name such as {target / 'report.html'}")
    write_text_atomic(target, render_report(result, config, base))
    return target
