"""Options shared by the commands, and the helpers that turn them into library objects."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

VehicleOpt = Annotated[str, typer.Option("--vehicle", "-v", help="Library name (see `lidarplace vehicles`), `box`, or a mesh file.")]
ScaleOpt = Annotated[Optional[float], typer.Option("--scale", help="Multiply mesh coordinates by this to get metres.")]
UnitsOpt = Annotated[Optional[str], typer.Option("--units", help="Mesh units: mm, cm, m or in (instead of --scale).")]
UpOpt = Annotated[Optional[str], typer.Option("--up", help="Mesh axis that points up, e.g. +z, +y.")]
ForwardOpt = Annotated[Optional[str], typer.Option("--forward", help="Mesh axis that points forward, e.g. +x, -y.")]
LidarOpt = Annotated[str, typer.Option("--lidar", "-l", help="LiDAR preset: thesis, geneticopt, carla-default, vlp16, hdl32e, hdl64e, os1-64, os1-128.")]
SeedOpt = Annotated[int, typer.Option("--seed", help="Seed of every random choice (numpy Generator).")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")]
NoProgressOpt = Annotated[bool, typer.Option("--no-progress", help="No progress bars.")]
RadiusOpt = Annotated[float, typer.Option("--radius", help="Test cylinder radius, metres.")]
HeightOpt = Annotated[float, typer.Option("--height", help="Test cylinder wall height, metres.")]
CellOpt = Annotated[float, typer.Option("--cell-size", help="Cell edge on the wall, metres.")]
WeightingOpt = Annotated[str, typer.Option("--weighting", help="Metric: base2 (Kim & Park), base4, linear or binary.")]
ThresholdOpt = Annotated[int, typer.Option("--threshold", help="binary metric: sensors needed for a cell to count.")]
BackendOpt = Annotated[str, typer.Option("--backend", help="Ray caster: auto, mitsuba or embreex.")]
OutOpt = Annotated[Optional[Path], typer.Option("--out", "-o", help="Run directory for config.json and result.json.")]


def import_options(scale=None, units=None, up=None, forward=None) -> dict:
    """Only the importer options the user gave."""
    opts = {"scale": scale, "units": units, "up": up, "forward": forward}
    return {k: v for k, v in opts.items() if v is not None}


def load_vehicle_cli(spec: str, scale=None, units=None, up=None, forward=None):
    from ..vehicle import load_vehicle

    return load_vehicle(spec, **import_options(scale, units, up, forward))


def cylinder_cli(radius: float, height: float, cell_size: float):
    from ..occupancy import Cylinder

    return Cylinder(radius=radius, height=height, cell_size=cell_size)


def console(stderr: bool = False):
    from rich.console import Console

    return Console(stderr=stderr, highlight=False)


def mounts_table(mounts: list[dict], title: str | None = None, coverage=None):
    """A Rich table of mounts (dicts with x, y, z, roll, pitch, yaw), optionally with each sensor's coverage."""
    from rich.table import Table

    t = Table(title=title)
    columns = ["sensor", "x [m]", "y [m]", "z [m]", "roll", "pitch", "yaw"] + (["cells seen"] if coverage is not None else [])
    for col in columns:
        t.add_column(col, justify="right")
    for n, m in enumerate(mounts):
        row = [str(n + 1), f"{m['x']:.3f}", f"{m['y']:.3f}", f"{m['z']:.3f}",
               f"{m.get('roll', 0):g}", f"{m.get('pitch', 0):g}", f"{m.get('yaw', 0):g}"]
        if coverage is not None:
            row.append(f"{coverage[n]:.1%}")
        t.add_row(*row)
    return t
