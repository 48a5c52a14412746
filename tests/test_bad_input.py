"""The bad-input corpus: every command, wider than the cases the issues listed (issue 12).

Each case must end with exit status 2, one line on stderr that names the problem (a fragment of it
is given), no traceback, and a run folder exactly as it was: an existing finished run (``{RUN}``)
keeps every file byte for byte, and a new folder (``{NEW}``) is not left behind. ``{FILE}`` is an
existing plain file, ``{MESH}`` a small valid OBJ, ``{DIR}`` a scratch folder.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from lidarplace.cli import main
from lidarplace.runio import LOCK_NAME, write_json_atomic
from lidarplace.vehicle import Vehicle

AT = ["--at", "1.5,1,1.835", "--at", "-1.5,-1,1.835"]

CORPUS = [
    # --- the command line itself ------------------------------------------------------------
    ("nosuch", "No such command"),
    ("--nosuch", "No such option"),
    ("evaluate --at 0,0,2 --nosuch 3", "No such option"),
    ("optimize --k abc", "'--k'"),
    ("optimize --k", "requires an argument"),
    # --- evaluate -----------------------------------------------------------------------------
    ("evaluate", "--at"),
    ("evaluate --at abc", "--at 'abc'"),
    ("evaluate --at 1,2", "--at '1,2'"),
    ("evaluate --at 0,0,inf", "finite"),
    ("evaluate --at 0,0,1.835,0,0,abc", "--at"),
    ("evaluate --at 50,0,1.835", "outside the test cylinder"),
    ("evaluate --at 0,0,1", "inside the vehicle"),
    ("evaluate --at 0,0,1.835 --at 0.05,0,1.86", "closer than their bodies"),
    ("evaluate --at 0,0,1.835 --at 0,0,1.835", "closer than their bodies"),
    ("evaluate --at 0,0,2 --lidar nope", "nope"),
    ("evaluate --at 0,0,2 --vehicle nosuchcar", "nosuchcar"),
    ("evaluate --at 0,0,2 --vehicle variant:box:1", "the test box has no variants"),
    ("evaluate --at 0,0,2 --vehicle variant:vehicle.audi.tt:x", "variant:BLUEPRINT:SEED"),
    ("evaluate --at 0,0,2 --vehicle /no/such/car.obj", "/no/such/car.obj"),
    ("evaluate --at 0,0,2 --vehicle {FILE}", "unknown mesh format"),
    ("evaluate --at 0,0,2 --seed -1", "'--seed'"),
    ("evaluate --at 0,0,2 --seed abc", "'--seed'"),
    ("evaluate --at 0,0,2 --radius abc", "'--radius'"),
    ("evaluate --at 0,0,2 --radius -3", "radius"),
    ("evaluate --at 0,0,2 --cell-size 0", "cell"),
    ("evaluate --at 0,0,2 --weighting cubic", "weighting"),
    ("evaluate --at 0,0,2 --sector front=abc", "--sector"),
    ("evaluate --at 0,0,2 --backend nope", "nope"),
    ("evaluate --at 0,0,2 --plot", "--plot needs --out"),
    ("evaluate --at 0,0,2 --out {FILE}", "exists and is not a directory"),
    ("evaluate --at 0,0,2 --out {FILE}/run", "is a file, not a directory"),
    ("evaluate --at 0,0,2 --vehicle nosuchcar --out {RUN}", "nosuchcar"),
    ("evaluate --at 0,0,2 --vehicle nosuchcar --out {NEW}", "nosuchcar"),
    # --- vehicles ------------------------------------------------------------------------------
    ("vehicles show", "Missing argument"),
    ("vehicles show nosuchcar", "nosuchcar"),
    ("vehicles show variant:box:2", "the test box has no variants"),
    ("vehicles show box --spacing 0", "spacing"),
    ("vehicles show box --spacing abc", "'--spacing'"),
    ("vehicles show box --out {FILE}/x.png", "is a file, not a directory"),
    ("vehicles show {MESH} --units parsec --no-picture", "parsec"),
    ("vehicles show {MESH} --up +x --forward -x --no-picture", "must be different axes"),
    ("evaluate --at 0,0,2 --vehicle {MESH} --forward w", "forward axis 'w'"),
    ("vehicles --seed -1", "'--seed'"),
    # --- optimize ------------------------------------------------------------------------------
    ("optimize --k 0", "k"),
    ("optimize --method nope", "nope"),
    ("optimize --method all,greedy", "cannot be mixed"),
    ("optimize --budget abc", "--budget 'abc'"),
    ("optimize --region nowhere", "nowhere"),
    ("optimize --box 1,2,3", "--box"),
    ("optimize --roll a,b", "--roll"),
    ("optimize --option nodot=1", "METHOD.FIELD=VALUE"),
    ("optimize --seed -1", "'--seed'"),
    ("optimize --out {FILE}", "not a directory"),
    ("optimize --vehicle nosuchcar --out {NEW}", "nosuchcar"),
    # --- train ---------------------------------------------------------------------------------
    ("train", "--out"),
    ("train --out {NEW} --steps 0", "--steps"),
    ("train --out {NEW} --holdout 2", "--holdout"),
    ("train --out {NEW} --holdout abc", "--holdout 'abc'"),
    ("train --out {NEW} --set nosuch=1", "--set 'nosuch=1'"),
    ("train --out {NEW} --set actor_hidden=[[1]]", "actor_hidden"),
    ("train --out {NEW} --set actor_lr=abc", "actor_lr"),
    ("train --out {NEW} --set actor_lr=-1", "actor_lr"),
    ("train --out {NEW} --set k=3 --k 4", "disagree"),
    ("train --out {NEW} --network nope", "nope"),
    ("train --out {NEW} --action-frame nope", "--action-frame"),
    ("train --out {NEW} --keep nope", "--keep"),
    ("train --out {NEW} --turn 2", "--turn"),
    ("train --out {NEW} --climb -1", "--climb"),
    ("train --out {NEW} --k 0", "'--k'"),
    ("train --out {NEW} --seed -1", "'--seed'"),
    ("train --out {FILE}", "exists and is not a directory"),
    ("train --out {FILE}/run", "is a file, not a directory"),
    ("train --out {NEW} --vehicles nosuchcar --holdout 0", "nosuchcar"),
    ("train --out {RUN} --vehicles nosuchcar --holdout 0", "nosuchcar"),
    # --- place ---------------------------------------------------------------------------------
    ("place --policy /no/such/run", "--policy /no/such/run"),
    ("place --policy {FILE}", "not a lidarplace policy"),
    ("place --k 3", "not k = 3"),
    ("place --points 100", "not 100"),
    ("place --refine --refine-budget abc", "--refine-budget 'abc'"),
    ("place --vehicle nosuchcar", "nosuchcar"),
    ("place --lidar nope", "nope"),
    ("place --seed -1", "'--seed'"),
    ("place --out {FILE}", "exists and is not a directory"),
    ("place --vehicle nosuchcar --out {RUN}", "nosuchcar"),
    # --- experiment ----------------------------------------------------------------------------
    ("experiment", "Missing argument"),
    ("experiment nope --out {NEW}", "unknown experiment 'nope'"),
    ("experiment table-4-1 --out {NEW} --box-run /no/such/run", "--box-run /no/such/run"),
    ("experiment holdout --out {NEW} --two-thirds-run /no/such/run", "--two-thirds-run /no/such/run"),
    ("experiment table-4-1 --out {NEW} --optimizer-budget abc", "--optimizer-budget 'abc'"),
    ("experiment table-4-1 --out {FILE}", "exists and is not a directory"),
    ("experiment table-4-1 --out {NEW} --seed -1", "'--seed'"),
    # --- report --------------------------------------------------------------------------------
    ("report {DIR}/nowhere", "no result.json"),
    ("report {RUN} --out {DIR}", "is a directory"),
    ("report {RUN} --out {FILE}/r.html", "is a file, not a directory"),
    ("report {RUN} --seed -1", "'--seed'"),
]

BAD_RESULTS = [
    # result.json contents `report` must refuse, and a fragment of the line naming the field
    ([1, 2], "a JSON list"),
    ("text", "a string"),
    ({"schema_version": 1}, "no 'kind'"),
    ({"score": 0.5}, "schema_version"),
    ({"schema_version": 99, "kind": "evaluate"}, "newer"),
    ({"schema_version": 1, "kind": "evaluate", "mounts": [{"x": "a", "y": 0, "z": 1}]}, "mounts[0].x"),
    ({"schema_version": 1, "kind": "evaluate", "mounts": [[1, 2]]}, "mounts[0]"),
    ({"schema_version": 1, "kind": "evaluate", "mounts": [{"x": None, "y": 0, "z": 1}]}, "mounts[0].x"),
    ({"schema_version": 1, "kind": "evaluate", "mounts": [{"y": 0, "z": 1}]}, "no 'x'"),
    ({"schema_version": 1, "kind": "evaluate", "mounts": {"x": 1}}, "mounts is a JSON object"),
    ({"schema_version": 1, "kind": "optimize", "best": [], "methods": {}}, "best is a JSON list"),
    ({"schema_version": 1, "kind": "optimize", "methods": {"ga": None}}, "methods.ga"),
    ({"schema_version": 1, "kind": "optimize", "best": {"mounts": [{"x": 1, "y": 0, "z": True}]}}, "best.mounts[0].z"),
    ({"schema_version": 1, "kind": "place", "k": "4"}, "k is a string"),
    ({"schema_version": "1", "kind": "evaluate"}, "schema_version"),
]


def _snapshot(folder: Path) -> dict:
    """Every file's bytes below ``folder`` (the lock's own files aside)."""
    if not folder.exists():
        return {}
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and not p.name.startswith(LOCK_NAME)}


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    """A finished evaluate run (the template copied for every case)."""
    run = tmp_path_factory.mktemp("template") / "run"
    assert main(["evaluate", *AT, "--out", str(run)]) == 0
    return run


def _one_line(capsys) -> str:
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert err, "nothing on stderr"
    assert "\n" not in err, f"more than one line:\n{err}"
    assert "Traceback" not in err and "Traceback" not in captured.out
    return err


@pytest.mark.parametrize("case, fragment", CORPUS, ids=[c for c, _ in CORPUS])
def test_corpus_case(case, fragment, finished_run, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(finished_run, run)
    afile = tmp_path / "afile.txt"
    afile.write_text("not a mesh, not a folder\n")
    mesh = tmp_path / "car.obj"
    Vehicle.box(4.0, 1.8, 1.5).to_trimesh().export(mesh)
    new = tmp_path / "new-run"
    before = _snapshot(run)
    args = [a.format(RUN=run, NEW=new, FILE=afile, MESH=mesh, DIR=tmp_path) for a in case.split()]
    capsys.readouterr()
    assert main(args) == 2
    err = _one_line(capsys)
    assert err.startswith("error:") and fragment in err
    assert _snapshot(run) == before, "the finished run folder changed"
    assert not new.exists(), f"a new folder was left behind: {sorted(p.name for p in new.iterdir())}"
    assert afile.read_text() == "not a mesh, not a folder\n"


@pytest.mark.parametrize("content, fragment", BAD_RESULTS, ids=[str(c)[:40] for c, _ in BAD_RESULTS])
def test_report_refuses_a_result_of_the_wrong_shape(content, fragment, tmp_path, capsys):
    write_json_atomic(tmp_path / "result.json", content)
    before = _snapshot(tmp_path)
    assert main(["report", str(tmp_path)]) == 2
    err = _one_line(capsys)
    assert fragment in err and "result.json" in err
    assert _snapshot(tmp_path) == before and not (tmp_path / "report.html").exists()


def test_report_refuses_a_config_of_another_run(finished_run, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(finished_run, run)
    config = json.loads((run / "config.json").read_text())
    write_json_atomic(run / "config.json", {**config, "seed": config["seed"] + 1})
    assert main(["report", str(run)]) == 2
    assert "another run" in _one_line(capsys)
    assert main(["report", str(finished_run), "--out", str(tmp_path / "ok.html")]) == 0  # its own pair is fine
