"""What every command shares (issue 12): one-line errors, --version, the help, run-folder locks and
consistency, progress lines without a terminal, Ctrl-C and resuming, and --set with the options."""

from __future__ import annotations

import io
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import lidarplace
from lidarplace.cli import main
from lidarplace.errors import InputError
from lidarplace.runio import begin_run, hold_run_folder, read_result, write_json_atomic, write_run

REPO = Path(__file__).resolve().parent.parent


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": str(REPO / "src") + os.pathsep + os.environ.get("PYTHONPATH", "")}


# --- the command line ------------------------------------------------------------------------

def test_version(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"lidarplace {lidarplace.__version__}"


def test_python_dash_m_runs_the_cli():
    done = subprocess.run([sys.executable, "-m", "lidarplace", "--version"], capture_output=True, text=True,
                          env=_env(), timeout=120)
    assert done.returncode == 0 and done.stdout.strip() == f"lidarplace {lidarplace.__version__}"


def test_typer_type_errors_are_one_line(capsys):
    assert main(["optimize", "--k", "abc"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: Invalid value for '--k'") and "╭" not in err


def test_help_shows_no_bool_type_for_flags(capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "200")
    assert main(["evaluate", "--help"]) == 0
    out = capsys.readouterr().out
    assert "--json" in out and "--no-bodies" in out and "<float>" in out  # typed options keep their type
    assert "<bool>" not in out


# --- run folders ---------------------------------------------------------------------------------

def test_a_second_process_on_a_run_folder_is_refused_naming_the_first(tmp_path, capsys):
    run = tmp_path / "run"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\nfrom lidarplace.runio import hold_run_folder\n"
                               f"with hold_run_folder({str(run)!r}, 'lidarplace train --out x'):\n"
                               "    print('held', flush=True); time.sleep(60)"],
        stdout=subprocess.PIPE, text=True, env=_env())
    try:
        assert holder.stdout.readline().strip() == "held"
        assert main(["evaluate", "--at", "0,0,1.835", "--out", str(run)]) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and "in use by" in err and f"pid {holder.pid}" in err and "lidarplace train" in err
        assert not (run / "result.json").exists()
    finally:
        holder.kill()
        holder.wait()
    assert main(["evaluate", "--at", "0,0,1.835", "--out", str(run)]) == 0  # free again
    assert (run / "result.json").is_file()


def test_the_lock_is_released_after_bad_input(tmp_path):
    run = tmp_path / "run"
    with pytest.raises(InputError):
        with hold_run_folder(run):
            raise InputError("bad")
    assert not run.exists()  # it was ours and held nothing else
    with hold_run_folder(run):
        (run / "x.txt").write_text("kept")
    assert (run / "x.txt").read_text() == "kept"


def test_a_run_started_again_with_other_settings_never_disagrees_with_itself(tmp_path):
    write_run(tmp_path, {"k": 4}, {"kind": "evaluate", "k": 4, "score": 0.9, "mounts": []})
    begin_run(tmp_path, {"k": 3})  # then killed before its result.json
    assert json.loads((tmp_path / "config.json").read_text()) == {"k": 3}
    assert not (tmp_path / "result.json").exists()
    kept = json.loads((tmp_path / "result.superseded.json").read_text())
    assert kept["k"] == 4 and json.loads((tmp_path / "config.superseded.json").read_text()) == {"k": 4}
    write_run(tmp_path, {"k": 3}, {"kind": "evaluate", "k": 3, "score": 0.8, "mounts": []})
    assert read_result(tmp_path)["k"] == 3
    begin_run(tmp_path, {"k": 3})  # the same settings again (a resume) keep their result
    assert read_result(tmp_path)["k"] == 3


def test_a_config_json_that_is_a_list_beside_a_train_checkpoint_is_refused(tmp_path, capsys):
    (tmp_path / "checkpoint.pt").write_bytes(b"x")
    write_json_atomic(tmp_path / "config.json", [])
    assert main(["train", "--vehicles", "box", "--holdout", "0", "--steps", "5", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "config.json" in err and "a JSON list" in err


# --- progress without a terminal --------------------------------------------------------------

def test_progress_lines_every_five_percent():
    from lidarplace.cli.common import ProgressLines

    stream = io.StringIO()
    lines = ProgressLines("training", 1000, stream=stream)
    for step in range(1, 1001):
        lines.update(step)
    out = stream.getvalue().splitlines()
    assert len(out) == 20  # 50, 100, ..., 1000
    assert out[0].startswith("training: 50/1000 steps (5%)") and out[-1].startswith("training: 1000/1000 steps (100%)")
    resumed = io.StringIO()
    again = ProgressLines("training", 1000, start=430, stream=resumed)
    for step in range(431, 1001):
        again.update(step)
    assert resumed.getvalue().splitlines()[0].startswith("training: 450/1000")


# --- train: --set and the options, Ctrl-C, resuming ---------------------------------------------

@pytest.fixture()
def captured_train(monkeypatch):
    """rl.train.train replaced by a recorder of the TrainConfig it is given (and the figures of its
    run, which it does not make, by nothing)."""
    import lidarplace.report.training as report_training
    import lidarplace.rl.train as rl_train

    seen = {}

    def fake(out, cfg, progress=True, on_step=None):
        seen["cfg"] = cfg
        return {"steps": cfg.steps, "train_vehicles": [], "holdout_vehicles": [], "timings": {"steps_per_second": 1.0},
                "final_greedy": {"train_mean": 0.0}, "policy_step": 0,
                "q_grid": {"size": 0, "vehicle": "box", "pearson": 0.0, "spearman": 0.0}}

    monkeypatch.setattr(rl_train, "train", fake)
    monkeypatch.setattr(report_training, "write_train_figures", lambda out, result: None)
    return seen


@pytest.mark.parametrize("given, field, value", [
    (["--set", "network=dense"], "network", "dense"),
    (["--set", "seed=7"], "seed", 7),
    (["--set", "k=3"], "k", 3),
    (["--set", "n_points=128"], "n_points", 128),
    (["--k", "3"], "k", 3),
    (["--set", "k=3", "--k", "3"], "k", 3),
])
def test_set_is_not_overridden_by_the_options_defaults(given, field, value, captured_train, tmp_path):
    assert main(["train", "--vehicles", "box", "--holdout", "0", "--out", str(tmp_path / "r"), *given]) == 0
    assert getattr(captured_train["cfg"].agent, field) == value


def test_set_and_an_option_that_disagree_are_refused(captured_train, tmp_path, capsys):
    assert main(["train", "--vehicles", "box", "--out", str(tmp_path / "r"), "--set", "seed=7", "--seed", "8"]) == 2
    assert "disagree" in capsys.readouterr().err and "cfg" not in captured_train


def test_ctrl_c_says_where_and_the_same_command_resumes(tmp_path):
    """A real run: SIGINT after some steps exits 130 with its line; the same command says it
    resumed from that step (and only then) and finishes."""
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "lidarplace", "train", "--vehicles", "box", "--holdout", "0", "--steps", "160",
           "--eval-every", "0", "--checkpoint-every", "10", "--set", "learning_starts=20", "--set", "batch_size=8",
           "--set", "point_widths=16", "--set", "actor_hidden=16", "--set", "critic_hidden=16,16",
           "--points", "32", "--lidar", "vlp16", "--out", str(out)]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=_env())
    lines = []
    deadline = time.time() + 300
    while time.time() < deadline:
        line = proc.stderr.readline()
        lines.append(line)
        if re.match(r"training: \d+/160 steps \((1\d|2\d)%\)", line):  # progress lines, no terminal
            break
    else:
        proc.kill()
        pytest.fail(f"no progress lines: {lines}")
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130
    last = [ln for ln in err.strip().splitlines() if ln.strip()][-1]
    m = re.fullmatch(r"interrupted at step (\d+); run the same command to resume", last)
    assert m, err
    step = int(m.group(1))
    assert 10 <= step < 160 and "Traceback" not in err
    assert not any("resum" in ln for ln in lines)  # a fresh run never says it resumed
    again = subprocess.run(cmd, capture_output=True, text=True, env=_env(), timeout=600)
    assert again.returncode == 0, again.stderr
    assert f"resuming the run in {out} at step {step} of 160" in again.stderr
    assert f"resumed the run in {out} at step {step}" in " ".join(again.stdout.split())  # Rich wraps lines
    assert read_result(out)["steps"] == 160
