"""`lidarplace evaluate`: the %LO_k of a given placement."""

from __future__ import annotations

from typing import Annotated, Optional

import typer

from . import app
from .common import (
    BackendOpt, ThresholdOpt, WeightingOpt,
    CellOpt, ForwardOpt, HeightOpt, JsonOpt, LidarOpt, NoProgressOpt, OutOpt, RadiusOpt, ScaleOpt, SeedOpt, UnitsOpt,
    UpOpt, VehicleOpt, console, cylinder_cli, import_options, load_vehicle_cli, mounts_table,
)


@app.command()
def evaluate(
    at: Annotated[Optional[list[str]], typer.Option("--at", help="Sensor optical centre X,Y,Z[,ROLL,PITCH,YAW] (metres, degrees); once per sensor. None with --plot: the %LO_1 map of one sensor anywhere, nothing placed yet.")] = None,
    vehicle: VehicleOpt = "box",
    lidar: LidarOpt = "thesis",
    weighting: WeightingOpt = "base2",
    threshold: ThresholdOpt = 1,
    sector: Annotated[Optional[list[str]], typer.Option("--sector", help="Sector weight NAME=W (front, left, back, right); repeatable.")] = None,
    multires: Annotated[bool, typer.Option("--multires", help="Also the multi-resolution score (grids 120..1200).")] = False,
    normalisation: Annotated[str, typer.Option(help="weights (ours: a sector-weighted score over the weights' sum, the multi-resolution area over 1,080) or cells (Berens et al.'s: over the cell count, the raw area).")] = "weights",
    no_bodies: Annotated[bool, typer.Option("--no-bodies", help="Ignore occlusion by the other sensors' bodies.")] = False,
    radius: RadiusOpt = 10.0,
    height: HeightOpt = 4.0,
    cell_size: CellOpt = 0.2,
    scale: ScaleOpt = None,
    units: UnitsOpt = None,
    up: UpOpt = None,
    forward: ForwardOpt = None,
    backend: BackendOpt = "auto",
    seed: SeedOpt = 0,
    json_out: JsonOpt = False,
    out: OutOpt = None,
    plot: Annotated[bool, typer.Option("--plot", help="Write figures beside the result (needs --out).")] = False,
    no_progress: NoProgressOpt = False,
) -> None:
    """Score sensors at the given mounts: %LO_k, per-sensor coverage, blind cells."""
    from ..errors import InputError
    from ..evaluate import Evaluator, MetricSpec
    from ..lidar import Mount, get_lidar
    from ..runio import to_json, vehicle_record, write_run

    mounts = [Mount.parse(a) for a in at or []]
    if normalisation not in ("weights", "cells"):
        raise InputError(f"--normalisation {normalisation!r}: expected weights or cells")
    sectors = {}
    for item in sector or []:
        name, _, w = item.partition("=")
        try:
            sectors[name.strip()] = float(w)
        except ValueError:
            raise InputError(f"--sector {item!r}: expected NAME=WEIGHT") from None
    model = get_lidar(lidar)
    veh = load_vehicle_cli(vehicle, scale, units, up, forward)
    ev = Evaluator(veh, model, cylinder_cli(radius, height, cell_size),
                   MetricSpec(weighting, threshold, tuple(sorted(sectors.items())), normalisation), backend)
    if not mounts:
        _empty_map(veh, ev, out, plot, seed, no_progress, json_out, import_options(scale, units, up, forward))
        return
    result = ev.evaluate(mounts, occlude_bodies=not no_bodies)
    data = result.to_dict()
    data["vehicle"] = {"name": veh.name, "source": veh.source, "size": [float(x) for x in veh.size]}
    if multires:
        data["multires"] = ev.multires(mounts)
    if out is not None:
        config = {"command": "evaluate", "vehicle": vehicle, "lidar": model.to_dict(), "at": at,
                  "weighting": weighting, "threshold": threshold, "sectors": sectors, "no_bodies": no_bodies,
                  "cylinder": ev.cylinder.to_dict(), "import": import_options(scale, units, up, forward),
                  "backend": backend, "seed": seed}
        record = vehicle_record(veh, import_options(scale, units, up, forward))
        write_run(out, config, {"kind": "evaluate", **data, "vehicle": record, "counts": result.counts.tolist(),
                                "visibility": result.visibility.astype(int).tolist()})
        if plot:
            try:
                from ..report.figures import evaluation_figures
            except ImportError:
                raise InputError("--plot: the figures module is not installed in this build") from None
            evaluation_figures(veh, result, out, progress=not no_progress, evaluator=ev)
    elif plot:
        raise InputError("--plot needs --out RUN_DIR to write the figures into")
    if json_out:
        typer.echo(to_json(data))
        return
    _print_table(data)


def _empty_map(veh, ev, out, plot: bool, seed: int, no_progress: bool, json_out: bool, import_opts: dict) -> None:
    """``evaluate --plot`` with no ``--at``: the %LO_1 of one sensor at each surface candidate, no sensor
    placed yet (the original's Fig. 4.5), into OUT/figures/next_sensor.{png,json}."""
    from ..errors import InputError
    from ..report.heatmap import empty_heatmap
    from ..runio import to_json, vehicle_record, write_run

    if not plot or out is None:
        raise InputError("no --at given: give sensors to score, or --plot --out RUN_DIR for the %LO_1 map with none placed")
    data = empty_heatmap(veh, ev, out, progress=not no_progress)
    config = {"command": "evaluate", "vehicle": veh.name, "lidar": ev.lidar.to_dict() if hasattr(ev.lidar, "to_dict") else str(ev.lidar),
              "at": [], "metric": ev.metric.to_dict(), "cylinder": ev.cylinder.to_dict(), "import": import_opts, "seed": seed}
    write_run(out, config, {"kind": "evaluate", **data, "vehicle": vehicle_record(veh, import_opts),
                            "cylinder": ev.cylinder.to_dict()})
    if json_out:
        typer.echo(to_json(data))
        return
    best = data["best"]
    console().print(f"%LO_1 of one sensor anywhere on {veh.name}: best {best['score']:.5f} at "
                    f"({best['x']:.3f}, {best['y']:.3f}, {best['z']:.3f}) m of {data['candidates']} candidates; "
                    f"map in {out}/figures/next_sensor.png")


def _print_table(data: dict) -> None:
    con = console()
    title = f"%LO_{data['k']} on {data['vehicle']['name']} ({data['lidar']}, grid {data['grid'][0]} x {data['grid'][1]})"
    con.print(mounts_table(data["mounts"], title, data["per_sensor_coverage"]))
    con.print(f"score %LO_{data['k']} = [bold]{data['score']:.5f}[/bold]   blind cells {data['blind_fraction']:.2%}   "
              f"{data['timings']['visibility'] * 1e3:.1f} ms ray casting ({data['backend']})")
    if "multires" in data:
        con.print(f"multi-resolution score = {data['multires']['area']:.5f}")
