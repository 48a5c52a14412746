"""The ``lidarplace`` command: thin Typer commands over the library.

Each command lives in its own module and registers itself on :data:`app`; heavy imports happen
inside the commands so ``--help`` stays instant.
"""

from __future__ import annotations

import logging
import sys

import typer

app = typer.Typer(
    name="lidarplace",
    help="Find where to mount LiDAR sensors on a vehicle, scored by ray-cast LiDAR occupancy %LO_k.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

# Command modules: each adds its commands to `app` on import.
_COMMANDS = ("evaluate", "vehicles", "optimize", "rl", "report", "beyond")


def _register() -> None:
    import importlib

    for name in _COMMANDS:
        try:
            importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}":
                raise


@app.callback()
def _root() -> None:
    """Find where to mount LiDAR sensors on a vehicle, scored by ray-cast LiDAR occupancy %LO_k."""


def main(argv: list[str] | None = None) -> int:
    """Entry point: bad input gets one line on stderr and exit status 2, never a traceback."""
    from ..errors import InputError

    logging.basicConfig(level=logging.WARNING, format="%(levelname)s: %(message)s")
    _register()
    try:
        app(args=argv, prog_name="lidarplace")  # Click's own usage errors exit 2 by themselves
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return 0


def run() -> None:
    sys.exit(main())
