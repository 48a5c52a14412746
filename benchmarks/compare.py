"""Benchmarks of two revisions side by side: `python -m benchmarks.compare --base REV [NAME ...]`.

Checks that a change leaves the `make bench` figures as they were ("the same figures, within
noise, before and after"). Each revision runs in its own interpreter (its own ``src`` and its own
``benchmarks/``, so each is measured by the benchmark code of its time); the runs alternate, round
by round, base then head, then head then base, so a busy neighbour or a drifting clock hits both
alike. Per row it prints the median of each side, their ratio (head / base), and the noise: the
larger of the two sides' spread over the rounds ((max - min) / median). A row whose ratio is
further from 1 than that noise is marked DIFF; scores and counts should be identical (ratio 1).

    python -m benchmarks.compare --base b8af49e core search           # head: this working tree
    python -m benchmarks.compare --base main --head r2-house --rounds 5 --rows 'ms/eval|evals/s' core search

A revision is written out with ``git archive`` into ``$TMPDIR/lidarplace-compare/<sha>`` (reused
when it is there); the working tree is used as it is, uncommitted changes included. Each side gets
a mesh and surface cache of its own (``LIDARPLACE_CACHE``), warm after the first round, and both
read the real meshes from this checkout's ``../shared/vehicles`` (or ``$LIDARPLACE_TEST_MESHES``).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
MARK = "@@compare-rows@@"
"""Prefix of the worker's one line of results on stdout (a benchmark may print lines of its own)."""

WORKER = f"""
import importlib, json, os, sys
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
import lidarplace
from benchmarks.run import Report
report = Report(sys.argv[1], echo=False)
importlib.import_module("benchmarks.bench_" + sys.argv[1]).run(report)
rows = [[name, float(value), unit] for name, value, unit, _ in report.rows]
print({MARK!r} + json.dumps({{"package": lidarplace.__file__, "rows": rows}}), flush=True)
"""


def _git(*args: str, cwd: Path = REPO) -> str:
    return subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True, text=True).stdout.strip()


def checkout(rev: str | None) -> tuple[Path, str]:
    """(a folder holding revision ``rev``, its label); None: this working tree as it is."""
    if rev is None:
        return REPO, f"worktree {_git('rev-parse', '--short', 'HEAD')}+"
    try:
        sha = _git("rev-parse", "--verify", f"{rev}^{{commit}}")
    except subprocess.CalledProcessError:
        raise SystemExit(f"compare: {rev!r} is not a revision of {REPO}") from None
    root = Path(tempfile.gettempdir()) / "lidarplace-compare" / sha
    if not (root / "benchmarks" / "run.py").is_file():
        partial = root.with_name(sha + ".partial")
        partial.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(["git", "archive", sha], cwd=REPO, check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(partial)], input=archive, check=True)
        partial.rename(root)
    return root, f"{rev} ({sha[:9]})"


def run_once(root: Path, name: str, cache: Path, timeout: float) -> list[list]:
    """One run of benchmark ``name`` in the tree at ``root``: its rows [name, value, unit]."""
    env = {**os.environ, "PYTHONPATH": f"{root / 'src'}{os.pathsep}{root}", "LIDARPLACE_CACHE": str(cache)}
    shared = REPO.parent / "shared" / "vehicles"  # a written-out revision has no ../shared beside it
    if "LIDARPLACE_TEST_MESHES" not in env and (shared / "manifest.csv").is_file():
        env["LIDARPLACE_TEST_MESHES"] = str(shared)
    proc = subprocess.run([sys.executable, "-c", WORKER, name], cwd=root, env=env, capture_output=True,
                          text=True, timeout=timeout)
    lines = [line for line in proc.stdout.splitlines() if line.startswith(MARK)]
    if proc.returncode != 0 or not lines:
        tail = "\n".join((proc.stderr or proc.stdout).strip().splitlines()[-5:])
        raise SystemExit(f"compare: benchmark {name} failed in {root} (exit {proc.returncode}):\n{tail}")
    data = json.loads(lines[-1][len(MARK):])
    if not Path(data["package"]).resolve().is_relative_to(root.resolve()):
        raise SystemExit(f"compare: {root} imported lidarplace from {data['package']}, not its own src")
    return data["rows"]


def measure(sides: list[tuple[Path, str]], names: list[str], rounds: int, timeout: float) -> dict:
    """{bench: {side index: {row: (unit, [values by round])}}}, the sides alternating in order."""
    out: dict = {name: {i: {} for i in range(len(sides))} for name in names}
    with tempfile.TemporaryDirectory(prefix="lidarplace-compare-cache-") as tmp:
        caches = [Path(tmp) / f"side-{i}" for i in range(len(sides))]
        for r in range(rounds):
            for name in names:
                order = list(range(len(sides))) if r % 2 == 0 else list(reversed(range(len(sides))))
                for i in order:
                    t = time.perf_counter()
                    for row, value, unit in run_once(sides[i][0], name, caches[i], timeout):
                        out[name][i].setdefault(row, (unit, []))[1].append(value)
                    print(f"  round {r + 1}/{rounds}: {name} on {sides[i][1]} ({time.perf_counter() - t:.0f} s)",
                          file=sys.stderr, flush=True)
    return out


def spread(values: list[float]) -> float:
    """(max - min) / |median| of a row's values over the rounds (0 for a constant row)."""
    mid = statistics.median(values)
    return (max(values) - min(values)) / abs(mid) if mid else (0.0 if max(values) == min(values) else float("inf"))


def table(results: dict, labels: list[str], rows: str | None) -> list[dict]:
    """One line a row present on both sides: medians, ratio, noise and the verdict."""
    keep = re.compile(rows) if rows else None
    lines = []
    for name, by_side in results.items():
        base, head = by_side[0], by_side[1]
        for row, (unit, values) in base.items():
            if row not in head or (keep and not keep.search(row)):
                continue
            other = head[row][1]
            b, h = statistics.median(values), statistics.median(other)
            ratio = h / b if b else (1.0 if h == b else float("inf"))
            noise = max(spread(values), spread(other))
            verdict = "same" if ratio == 1.0 else ("~" if abs(ratio - 1.0) <= noise else "DIFF")
            lines.append({"bench": name, "row": row, "unit": unit, "base": b, "head": h, "ratio": ratio,
                          "noise": noise, "verdict": verdict, "rounds": [len(values), len(other)]})
        for row in sorted(set(head) - set(base)):
            if not keep or keep.search(row):
                lines.append({"bench": name, "row": row, "unit": head[row][0], "verdict": "head only"})
        for row in sorted(set(base) - set(head)):
            if not keep or keep.search(row):
                lines.append({"bench": name, "row": row, "unit": base[row][0], "verdict": "base only"})
    return lines


def show(lines: list[dict], labels: list[str]) -> None:
    print(f"base: {labels[0]}\nhead: {labels[1]}")
    print(f"  {'row':<70} {'base':>10} {'head':>10} {'head/base':>9} {'noise':>7}  unit")
    bench = None
    for line in lines:
        if line["bench"] != bench:
            bench = line["bench"]
            print(f"== {bench} ==")
        if "ratio" not in line:
            print(f"  {line['row'][:70]:<70} {line['verdict']}")
            continue
        print(f"  {line['row'][:70]:<70} {line['base']:>10.4g} {line['head']:>10.4g} {line['ratio']:>9.3f} "
              f"{line['noise']:>6.1%}  {line['unit']:<8} {line['verdict']}")


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.compare", description=__doc__.split("\n\n")[0])
    parser.add_argument("names", nargs="*", help="benchmarks (core, search, ...; default: core search optimize)")
    parser.add_argument("--base", required=True, help="the revision before (a commit, branch or tag)")
    parser.add_argument("--head", help="the revision after (default: this working tree as it is)")
    parser.add_argument("--rounds", type=int, default=3, help="runs of each benchmark per side (default 3)")
    parser.add_argument("--rows", help="only the rows whose name matches this regular expression")
    parser.add_argument("--timeout", type=float, default=3600.0, help="seconds one benchmark run may take")
    parser.add_argument("--json", type=Path, help="also write the table as JSON here")
    args = parser.parse_args(argv)
    if args.rounds < 1:
        parser.error("--rounds must be at least 1")
    names = [n.removeprefix("bench_") for n in (args.names or ["core", "search", "optimize"])]
    missing = [n for n in names if not (REPO / "benchmarks" / f"bench_{n}.py").is_file()]
    if missing:
        parser.error(f"no benchmark {', '.join(missing)} in {REPO / 'benchmarks'}")
    sides = [checkout(args.base), checkout(args.head)]
    labels = [label for _, label in sides]
    lines = table(measure(sides, names, args.rounds, args.timeout), labels, args.rows)
    show(lines, labels)
    if args.json is not None:
        args.json.write_text(json.dumps({"base": labels[0], "head": labels[1], "rounds": args.rounds, "rows": lines},
                                        indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
