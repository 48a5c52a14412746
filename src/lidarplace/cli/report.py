"""`lidarplace report RUN_DIR`: one self-contained, offline HTML page of a run."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from . import app
from .common import NoProgressOpt, SeedOpt, console


@app.command()
def report(
    run_dir: Annotated[Path, typer.Argument(help="Run directory holding result.json (written by evaluate, optimize, rl ...).")],
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="HTML file to write (default RUN_DIR/report.html).")] = None,
    seed: SeedOpt = 0,
    no_progress: NoProgressOpt = False,
) -> None:
    """Write RUN_DIR/report.html: 3D view, figures and tables, from result.json alone (nothing is re-run)."""
    from ..report.html import write_report
    from ..report.figures import progress_bar

    # seed: the report draws nothing at random; accepted so every command takes --seed.
    del seed
    from ..report.fleet import is_fleet_dir, write_fleet_report

    write = write_fleet_report if is_fleet_dir(run_dir) else write_report  # batch and sweep folders
    with progress_bar("writing the report", not no_progress) as update:
        path = write(run_dir, out)
        if update is not None:
            update(1, 1)
    size = path.stat().st_size / 1e6
    console().print(f"report written to {path} ({size:.1f} MB)")
