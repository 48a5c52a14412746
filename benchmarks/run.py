"""`make bench`: run every benchmarks/bench_*.py module's ``run(report)`` and print what they measured.

Each benchmark measures its subject and its comparison side by side in the same run (medians of
repeats), so ratios stay meaningful on a shared, noisy machine. Timed assertions live here, never in
tests: a target that is missed is printed as MISSED, and the exit status stays 0.

    python -m benchmarks.run [NAME ...]     # e.g. `core`, `optimize`; default: all
    python -m benchmarks.run --contended [NAME ...]   # each benchmark quiet, then beside a busy process

Contended mode (``make bench BENCH="--contended rl startup"``): every benchmark runs twice, quiet and
then with a busy process of its own spinning on one core for the whole run
(:func:`benchmarks.common.busy_core`), and each row is printed with both values and their ratio.
A row may set ``contended_target`` (the value to meet under load) and ``min_ratio`` (contended /
quiet, for rates) besides its quiet target. Contention is how these machines, and users' laptops, run.
"""

from __future__ import annotations

import importlib
import pkgutil
import statistics
import sys
import time
from pathlib import Path


def _status(value: float, target: float | None, higher_is_better: bool, unit: str) -> str:
    if target is None:
        return ""
    ok = value >= target if higher_is_better else value <= target
    return ("ok" if ok else "MISSED") + f" (target {'>=' if higher_is_better else '<='} {target:g} {unit})"


class Report:
    """Collects lines: name, value, unit, and an optional target (value <= target, or >= for 'min').

    ``contended_target`` and ``min_ratio`` only count in contended mode (see the module doc).
    """

    def __init__(self, section: str, label: str = "", echo: bool = True):
        self.section = section
        self.label = label
        self.echo = echo
        self.rows: list[tuple] = []
        self.meta: dict[str, dict] = {}

    def __call__(self, name: str, value: float, unit: str = "", target: float | None = None, higher_is_better: bool = False,
                 contended_target: float | None = None, min_ratio: float | None = None):
        status = _status(value, target, higher_is_better, unit)
        self.rows.append((name, value, unit, status))
        self.meta[name] = {"target": target, "higher": higher_is_better, "contended_target": contended_target,
                           "min_ratio": min_ratio}
        if self.echo:
            print(f"  {self.label}{name:<58} {value:>12.4g} {unit:<10} {status}", flush=True)


def side_by_side(quiet: Report, busy: Report) -> None:
    """Print each row's quiet and contended values and their ratio, with every target's status."""
    print(f"  {'':<58} {'quiet':>10} {'contended':>10} {'ratio':>7}")
    values = {name: value for name, value, _, _ in busy.rows}
    for name, value, unit, quiet_status in quiet.rows:
        other = values.get(name)
        meta = quiet.meta[name]
        notes = [quiet_status] if quiet_status else []
        if other is None:
            print(f"  {name:<58} {value:>10.4g} {'-':>10} {'':>7} {unit:<8} {'; '.join(notes)}")
            continue
        ratio = other / value if value else float("nan")
        if meta["contended_target"] is not None:
            notes.append("contended " + _status(other, meta["contended_target"], meta["higher"], unit))
        if meta["min_ratio"] is not None:
            ok = ratio >= meta["min_ratio"]
            notes.append(f"ratio {'ok' if ok else 'MISSED'} (target >= {meta['min_ratio']:g})")
        print(f"  {name:<58} {value:>10.4g} {other:>10.4g} {ratio:>7.2f} {unit:<8} {'; '.join(notes)}", flush=True)


def median_time(fn, repeat: int = 7, warmup: int = 1) -> float:
    """Median wall-clock seconds of ``fn()`` over ``repeat`` runs after ``warmup`` runs."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main(argv: list[str]) -> int:
    import os

    # Before any benchmark imports torch (libgomp reads it once), as `lidarplace` itself does.
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    contended = "--contended" in argv
    argv = [a for a in argv if a != "--contended"]
    here = Path(__file__).parent
    names = sorted(m.name for m in pkgutil.iter_modules([str(here)]) if m.name.startswith("bench_"))
    wanted = [a if a.startswith("bench_") else f"bench_{a}" for a in argv]
    for name in names:
        if wanted and name not in wanted:
            continue
        module = importlib.import_module(f"benchmarks.{name}")
        print(f"\n== {name[6:]} ==", flush=True)
        t = time.perf_counter()
        if not contended:
            module.run(Report(name[6:]))
        else:
            from .common import busy_core

            quiet = Report(name[6:], "quiet      ")
            module.run(quiet)
            busy = Report(name[6:], "contended  ")
            with busy_core():
                module.run(busy)
            print(f"  -- {name[6:]}: quiet beside contended (a busy process on one core) --")
            side_by_side(quiet, busy)
        print(f"  ({time.perf_counter() - t:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
