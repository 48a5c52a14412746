"""`lidarplace train`, `lidarplace place`, `lidarplace experiment`: the DDPG placement policy."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from . import app
from .common import (
    ForwardOpt, JsonOpt, KOpt, LidarOpt, NoProgressOpt, OutOpt, ScaleOpt, SeedOpt, UnitsOpt, UpOpt, VehicleOpt, console, import_options, mounts_table,
)


@app.command()
def train(
    ctx: typer.Context,
    out: Annotated[Path, typer.Option("--out", "-o", help="Run directory (checkpoints, TensorBoard logs, curve, result.json); an existing run resumes.")],
    vehicles: Annotated[str, typer.Option(help="Training vehicles: `library`, a directory of meshes, or NAME,NAME,...")] = "library",
    holdout: Annotated[str, typer.Option(help="Fraction of the vehicles held out of training, e.g. 1/3 (seeded split).")] = "1/3",
    augment: Annotated[int, typer.Option(help="Random variants of the training library blueprints added to training (other sizes, roofs, roof fittings; never held out).")] = 0,
    k: KOpt = 4,
    preset: Annotated[str, typer.Option(help="Starting settings: default (ours) or original (the original's code: dense 6,000-point networks, log-cosh, random exploration, 1,000 steps, nearest-point snap; see lidarplace.rl.config). Options given explicitly override it.")] = "default",
    steps: Annotated[Optional[int], typer.Option(help="Environment steps (placements) in all (default 10,000; original preset 1,000).")] = None,
    points: Annotated[Optional[int], typer.Option("--points", help="Surface points observed per vehicle (default: the agent config's).")] = None,
    network: Annotated[Optional[str], typer.Option(help="Point encoder: pointnet (default) or dense (the original's flattened points).")] = None,
    noise: Annotated[Optional[str], typer.Option(help="Exploration noise: ou (default) or gaussian (sigma(t) = 1 / (t / 10 + 1) m, the original's).")] = None,
    explore: Annotated[Optional[str], typer.Option(help="While learning act by the policy plus noise (policy, default) or uniformly at random over the action box (random, the original's).")] = None,
    init: Annotated[Optional[str], typer.Option(help="Start from this policy or run's actor, critic and targets (`default`, a run directory or a policy file).")] = None,
    lidar: LidarOpt = "thesis",
    snap: Annotated[Optional[str], typer.Option(help="Action to mounts: candidate (nearest 5 cm mount candidate, default), surface (nearest surface point) or point (nearest scan point + 0.2 m along its normal, the original's).")] = None,
    region: Annotated[Optional[list[str]], typer.Option("--region", help="Surface region sensors may go (roof, bonnet, boot, front, rear, left, right, front_bumper, rear_bumper, or all); repeatable. Default: roof (original preset: all).")] = None,
    action_frame: Annotated[Optional[str], typer.Option(help="Box the action spans: placement (the allowed surface's bounding box, default), vehicle (its own, the observed points' frame) or fixed (the original's [-3,3] x [-3,3] x [0.5,3.5] m).")] = None,
    turn: Annotated[Optional[float], typer.Option(help="Probability that an episode shows the vehicle turned 180 degrees (front to back); default 0.5 (original preset 0).")] = None,
    climb: Annotated[Optional[float], typer.Option(help="Metres: a sensor snapped to the foot of a higher roof part within this radius moves onto it (0: plain snapping); default 0.2 (original preset 0).")] = None,
    checkpoint_every: Annotated[int, typer.Option(help="Steps between checkpoints.")] = 500,
    eval_every: Annotated[int, typer.Option(help="Steps between greedy-policy scorings on the training vehicles (the curve, and --keep best) (0: only at the end).")] = 500,
    keep: Annotated[str, typer.Option(help="policy.pt holds the best-scoring greedy policy of those scorings (best) or the last weights (last).")] = "best",
    workers: Annotated[int, typer.Option("--workers", help="Ray actors computing rewards while the learner updates (1: serial; deterministic per seed and worker count).")] = 1,
    set_: Annotated[Optional[list[str]], typer.Option("--set", help="Agent hyperparameter NAME=VALUE (see lidarplace.rl.config); repeatable.")] = None,
    seed: SeedOpt = 0,
    json_out: JsonOpt = False,
    no_progress: NoProgressOpt = False,
) -> None:
    """Train a DDPG placement policy on a set of vehicles (resumes an interrupted run in --out)."""
    from ..rl.train import parse_fraction, preset_config
    from ..runio import to_json
    from .common import command_line, run_folder

    changes = _parse_set(set_ or [])
    for option, name, value in (("--k", "k", k), ("--network", "network", network), ("--seed", "seed", seed),
                                ("--points", "n_points", points), ("--noise", "noise", noise),
                                ("--explore", "explore", explore)):
        _merge_option(ctx, changes, option, name, value)
    run = {"steps": steps, "snap": snap, "action_frame": action_frame, "turn": turn, "climb": climb}
    run = {name: v for name, v in run.items() if v is not None}
    if region:
        run["regions"] = None if "all" in region else tuple(region)
    cfg = preset_config(preset, vehicles=vehicles, holdout=parse_fraction(holdout), augment=augment, lidar=lidar,
                        checkpoint_every=checkpoint_every, eval_every=eval_every, keep=keep, init=init, workers=workers,
                        **run, agent=changes)
    agent = cfg.agent
    with run_folder(out, command_line()):
        result = _train_reporting(out, cfg, progress=not no_progress)
        from ..report.training import write_train_figures

        write_train_figures(out, result)
    if json_out:
        typer.echo(to_json({k: v for k, v in result.items() if k != "curve"}))
        return
    _print_trained(result, out, agent.k)


def _print_trained(result: dict, out: Path, k: int) -> None:
    """What a finished train run says: resumed or not, steps, the greedy score, the critic's fit, the files."""
    t = result["timings"]
    con = console()
    if result.get("resumed_from") is not None:
        con.print(f"resumed the run in {out} at step {result['resumed_from']}")
    con.print(f"trained {result['steps']} steps on {len(result['train_vehicles'])} vehicle(s) "
              f"({t['steps_per_second']:.2f} steps/s); held out {len(result['holdout_vehicles'])}")
    con.print(f"greedy %LO_{k} on the training vehicles: [bold]{result['final_greedy']['train_mean']:.4f}[/bold] "
              f"(policy.pt: the weights of step {result['policy_step']})")
    q = result["q_grid"]
    con.print(f"critic Q against the true %LO_{k} over {q['size']} x {q['size']} positions on {q['vehicle']}: "
              f"Pearson {q['pearson']:.3f}, Spearman {q['spearman']:.3f}")
    con.print(f"policy: {Path(out) / 'policy.pt'}   curve: {Path(out) / 'curve.png'}   TensorBoard: {Path(out) / 'tensorboard'}")


def _checkpoint_step(path: Path) -> int | None:
    """The step a checkpoint resumes from (what the interrupted run saved), or None."""
    try:
        import torch

        return int(torch.load(path, map_location="cpu", weights_only=True)["steps"])
    except Exception:  # no checkpoint, or one cut short by the interruption itself
        return None


def _merge_option(ctx: typer.Context, changes: dict, option: str, name: str, value) -> None:
    """A command option into the agent config's ``changes`` unless --set named the field; both
    given and disagreeing is refused (neither silently wins)."""
    from ..errors import InputError

    given = _given(ctx, {"n_points": "points"}.get(name, name))
    if name in changes:
        if given and value is not None and changes[name] != value:
            raise InputError(f"--set {name}={changes[name]} and {option} {value} disagree; give one of them")
        return
    if value is not None:
        changes[name] = value


def _given(ctx: typer.Context, param: str) -> bool:
    """Whether the user gave option ``param`` (not its default)."""
    source = ctx.get_parameter_source(param)
    return source is not None and source.name not in ("DEFAULT", "DEFAULT_MAP")


def _train_reporting(out: Path, cfg, progress: bool) -> dict:
    """rl.train.train with what the user should hear: "resumed at step N" (only when it did),
    progress lines every 5% when stderr is no terminal, and where a Ctrl-C stopped it."""
    import sys

    from ..errors import Interrupted
    from ..rl.train import train as run_train
    from .common import ProgressLines, interactive

    had_checkpoint = (Path(out) / "checkpoint.pt").is_file()
    seen = {"first": None, "last": None}
    lines: list[ProgressLines] = []

    def on_step(report: dict) -> None:
        step = int(report["step"])
        if seen["first"] is None:
            seen["first"] = step
            if had_checkpoint and step > 1:
                print(f"resuming the run in {out} at step {step - 1} of {cfg.steps}", file=sys.stderr, flush=True)
            if progress and not interactive():
                lines.append(ProgressLines("training", cfg.steps, start=step - 1))
        seen["last"] = step
        if lines:
            lines[0].update(step, f"reward {report['reward']:.3f}")

    try:
        result = run_train(out, cfg, progress=progress and interactive(), on_step=on_step)
    except KeyboardInterrupt:
        saved = _checkpoint_step(Path(out) / "checkpoint.pt")
        if saved is not None and (seen["last"] is not None or had_checkpoint):
            raise Interrupted(f"interrupted at step {saved}; run the same command to resume") from None
        if had_checkpoint:
            raise Interrupted("interrupted before training went on; run the same command to resume") from None
        raise Interrupted("interrupted before the first step; nothing to resume") from None
    if had_checkpoint:
        result["resumed_from"] = (seen["first"] - 1) if seen["first"] is not None else int(result["steps"])
    return result


def _parse_set(items: list[str]) -> dict:
    """NAME=VALUE pairs for DDPGConfig, typed by the field's default."""
    import json
    from dataclasses import fields

    from ..errors import InputError
    from ..rl.config import DDPGConfig

    types = {f.name: f for f in fields(DDPGConfig)}
    out = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or name not in types:
            raise InputError(f"--set {item!r}: expected NAME=VALUE with NAME one of {', '.join(sorted(types))}")
        default = getattr(DDPGConfig(), name)
        try:
            if isinstance(default, bool):
                if text.strip().lower() not in ("true", "false", "1", "0"):
                    raise ValueError
                value = text.strip().lower() in ("true", "1")
            elif isinstance(default, int):
                value = int(text)
            elif isinstance(default, float):
                value = float(text)
            elif isinstance(default, tuple):
                widths = json.loads(text if text.strip().startswith("[") else f"[{text}]")
                if not isinstance(widths, list) or not all(type(v) is int for v in widths):
                    raise InputError(f"--set {item!r}: expected layer widths as whole numbers, e.g. {name}=256,256")
                value = tuple(widths)
            else:
                value = text.strip()
        except (ValueError, json.JSONDecodeError):
            raise InputError(f"--set {item!r}: {text!r} is not a valid {type(default).__name__}") from None
        out[name] = value
    return out


@app.command()
def place(
    vehicle: VehicleOpt = "box",
    policy: Annotated[str, typer.Option(help="`default` (shipped), a training run directory, or a policy file.")] = "default",
    k: KOpt = 4,
    points: Annotated[Optional[int], typer.Option("--points", help="Surface points to observe (must be the policy's; default: the policy's).")] = None,
    refine: Annotated[bool, typer.Option("--refine", help="Polish the policy's answer: the optimizers' 1-swap local search on 5 cm mount candidates, then their full-score (occlusion-aware) refinement.")] = False,
    refine_budget: Annotated[str, typer.Option(help="Budget of --refine: evaluations, Ns seconds, or both.")] = "300000,60s",
    one_pass: Annotated[bool, typer.Option("--one-pass", help="The policy's raw answer: one forward pass, fully evaluated, no polish (see lidarplace.rl.polish).")] = False,
    samples: Annotated[int, typer.Option(min=1, help="Policy views to evaluate (fresh point samples, the vehicle turned and mirrored); the best full score is kept.")] = 1,
    lidar: Annotated[Optional[str], typer.Option("--lidar", "-l", help="LiDAR preset (default: the one the policy was trained with).")] = None,
    climb: Annotated[Optional[float], typer.Option(help="Metres: climb radius of the snap (default: the policy's own; 0: plain snapping).")] = None,
    scale: ScaleOpt = None,
    units: UnitsOpt = None,
    up: UpOpt = None,
    forward: ForwardOpt = None,
    seed: SeedOpt = 0,
    json_out: JsonOpt = False,
    out: OutOpt = None,
) -> None:
    """Place k sensors on a vehicle with a trained policy: one forward pass, fully evaluated, then a budgeted
    polish on a few dozen mount candidates (--one-pass: the forward pass alone). Says what it did and its wall time."""
    import contextlib

    from ..rl.policy import load_policy, policy_path
    from ..runio import check_out_dir
    from .common import command_line, load_vehicle_cli, parse_budget, run_folder

    if out is not None:
        check_out_dir(out)
    if refine:
        parse_budget(refine_budget, "--refine-budget")
    path = policy_path(policy)
    agent = load_policy(policy, k=k, n_points=points, inference_only=True)  # NumPy actor: no torch import
    veh = load_vehicle_cli(vehicle, scale, units, up, forward)
    with run_folder(out, command_line()) if out is not None else contextlib.nullcontext():
        data = _place_run(agent, veh, path, policy, vehicle, k, points, refine, refine_budget, lidar, climb,
                          import_options(scale, units, up, forward), seed, out, choice=(samples, not one_pass))
    if json_out:
        from ..runio import to_json

        typer.echo(to_json(data))
        return
    _print_place(data)


def _place_run(agent, veh, path, policy, vehicle, k, points, refine, refine_budget, lidar, climb, opts, seed, out,
               choice=(1, True)) -> dict:
    """The policy's placement (``choice``: policy views, polish; see lidarplace.rl.choose), and
    ``refine``: the refined answer beside it; written to ``out`` when given."""
    from ..lidar import Mount
    from ..rl.choose import choose_placement
    from ..runio import vehicle_record, write_run

    samples, polish = choice
    placed = choose_placement(agent, veh, seed=seed, samples=samples, polish=polish, lidar=lidar, climb=climb)
    _warn_overlap(placed)
    data = {
        "vehicle": veh.name, "policy": str(path), "k": agent.config.k, "n_points": agent.config.n_points,
        "score": placed["score"], "mounts": [m.to_dict() for m in placed["mounts"]],
        "inference_ms": placed["forward_ms"], "lidar": placed["env"].lidar.name,
        "climb": placed["env"].climb, "method": placed["method"], "one_pass_score": placed["one_pass_score"],
        "samples": placed["samples"], "evaluations": placed["evaluations"], "polish": placed["polish"],
        "times_ms": {name: placed[f"{name}_ms"] for name in ("forward", "one_pass", "samples", "polish", "extra", "setup", "wall")},
    }
    evaluation = placed["evaluation"]
    if refine:
        from ..rl.refine import refine_placement

        refined = refine_placement(placed["env"], placed["mounts"], budget=refine_budget, seed=seed)
        data["refined"] = refined
        # The refined placement is the answer; what it started from (the policy's answer) and the one pass stay beside it.
        data["policy_answer"] = {"score": data["score"], "mounts": data["mounts"], "method": data["method"]}
        data["one_pass"] = {"score": placed["one_pass_score"], "mounts": [m.to_dict() for m in placed["one_pass_mounts"]]}
        data["score"], data["mounts"] = refined["score"], refined["mounts"]
        evaluation = placed["env"].evaluator(0).evaluate([Mount(**m) for m in refined["mounts"]], check=False)
    if out is not None:
        config = {"command": "place", "vehicle": vehicle, "policy": policy, "policy_file": str(path), "k": k,
                  "points": points, "refine": refine, "refine_budget": refine_budget, "samples": samples, "one_pass": not polish,
                  "lidar": lidar, "climb": climb, "import": opts, "seed": seed}
        write_run(out, config, {"kind": "place", **data, "vehicle": vehicle_record(veh, opts),
                                "evaluation": evaluation.to_dict(), "counts": evaluation.counts.tolist()})
    return data


def _warn_overlap(placed: dict) -> None:
    """The policy's own answer is not refused, but two sensors on one spot are said out loud."""
    import logging

    from .common import overlapping_bodies

    pair = overlapping_bodies(placed["mounts"], placed["env"].lidar)
    if pair is not None:
        i, j, distance = pair
        logging.getLogger("lidarplace").warning(
            "the policy put sensors %d and %d %.3f m apart, closer than their bodies allow: the placement is not "
            "buildable as it stands (try --refine)", i + 1, j + 1, distance)


def _print_place(data: dict) -> None:
    con = console()
    if "refined" in data:
        r, start, one = data["refined"], data["policy_answer"], data["one_pass"]
        con.print(mounts_table(data["mounts"], f"{data['k']} sensors on {data['vehicle']}: policy {data['policy']}, refined "
                                               f"({r['evaluations']} cached and {r['full_evaluations']} full evaluations)"))
        con.print(f"score %LO_{data['k']} = [bold]{data['score']:.5f}[/bold] refined   "
                  f"(from the policy's {start['method']}: {start['score']:.5f}; one pass alone {one['score']:.5f}; "
                  f"forward pass {data['inference_ms']:.1f} ms)")
        con.print(mounts_table(start["mounts"], f"the policy's placement ({start['method']})"))
        return
    con.print(mounts_table(data["mounts"], f"{data['k']} sensors on {data['vehicle']} by policy {data['policy']}"))
    t = data["times_ms"]
    con.print(f"score %LO_{data['k']} = [bold]{data['score']:.5f}[/bold]   {data['method']}")
    parts = [f"forward pass {t['forward']:.1f} ms", f"points, snap and evaluation {t['one_pass']:.0f} ms"]
    parts += [f"{data['samples'] - 1} more samples {t['samples']:.0f} ms"] if data["samples"] > 1 else []
    parts += [f"polish {t['polish']:.0f} ms"] if data["polish"] is not None else []
    con.print(f"wall time {t['wall']:.0f} ms: vehicle set-up {t['setup']:.0f} ms, " + ", ".join(parts))
    if data["polish"] is not None:
        con.print(f"one pass alone: {data['one_pass_score']:.5f}" + ("" if data["polish"]["improved"] else " (the polish kept it)"))


@app.command()
def experiment(
    ctx: typer.Context,
    name: Annotated[str, typer.Argument(help="table-4-1 (the test box, k = 4), holdout (held-out vehicles, Fig. 4.6), sensitivity (configurations x k, Fig. 4.1) or berens (Berens et al. on vehicle.audi.etron, 4.3).")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Directory for the tables (Markdown, JSON), the figure and the training runs.")],
    steps: Annotated[int, typer.Option(help="Training steps of each policy the experiment trains itself.")] = 10_000,
    box_run: Annotated[Optional[Path], typer.Option(help="Policy trained on the box (else trained into OUT/train-box).")] = None,
    library_run: Annotated[Optional[Path], typer.Option(help="Policy trained on all library vehicles (else OUT/train-library).")] = None,
    two_thirds_run: Annotated[Optional[Path], typer.Option(help="Policy trained on 2/3 of the library (else OUT/train-two-thirds).")] = None,
    original_run: Annotated[Optional[Path], typer.Option(help="table-4-1: policy trained with --preset original on the box, its budget (else OUT/train-original).")] = None,
    original_our_budget_run: Annotated[Optional[Path], typer.Option(help="table-4-1: the same with our budget, --steps (else OUT/train-original-our-budget).")] = None,
    rows: Annotated[Optional[str], typer.Option(help="table-4-1: rows, comma-separated (box, library, two-thirds, untrained, original, original-our-budget; default all).")] = None,
    evaluations: Annotated[int, typer.Option(help="Evaluations per policy (fresh point samples).")] = 20,
    vehicles: Annotated[str, typer.Option(help="holdout: the vehicle set split 2/3 : 1/3; sensitivity: the training vehicles (library, DIR or NAME,...).")] = "library",
    vehicle: Annotated[Optional[str], typer.Option(help="sensitivity: the vehicle scored (default box); berens: the vehicle (default vehicle.audi.etron).")] = None,
    extra: Annotated[Optional[str], typer.Option(help="holdout: more unseen vehicles (DIR of meshes or NAME,...), e.g. ../shared/vehicles.")] = None,
    config: Annotated[Optional[list[str]], typer.Option("--config", help="sensitivity: a configuration LABEL:NAME=VALUE;NAME=VALUE (DDPGConfig fields); repeatable (default: ours and four of the original's choices).")] = None,
    ks: Annotated[str, typer.Option(help="sensitivity: the k values, comma-separated.")] = "1,2,3,4",
    policy: Annotated[str, typer.Option(help="berens: the policy (`default`, a run or a file).")] = "default",
    lidar: Annotated[Optional[str], typer.Option("--lidar", "-l", help="berens: the LiDAR of every row (default the policy's; geneticopt: Berens et al.'s).")] = None,
    normalisation: Annotated[str, typer.Option(help="berens: weights (ours) or cells (Berens et al.'s normalisation).")] = "weights",
    optimizer_budget: Annotated[Optional[str], typer.Option(help="Budget of each optimizer run (default 30s; berens: Berens et al.'s 12,020 evaluations).")] = None,
    methods: Annotated[Optional[str], typer.Option(help="Optimizers, comma-separated (default: greedy,ga,cmaes,milp for table-4-1; "
                                                         "greedy,milp for holdout; ga,greedy,milp for berens).")] = None,
    refine: Annotated[bool, typer.Option("--refine/--no-refine", help="holdout, berens: also the refined placements.")] = True,
    set_: Annotated[Optional[list[str]], typer.Option("--set", help="Agent hyperparameter NAME=VALUE of the policies the experiment trains; repeatable.")] = None,
    leave_one_class_out: Annotated[bool, typer.Option("--leave-one-class-out", help="holdout: train without each class (library body style, manifest class) and test on it; --vehicles default library,../shared/vehicles, --steps per class.")] = False,
    classes: Annotated[Optional[str], typer.Option(help="holdout --leave-one-class-out: the classes, comma-separated (default: every class of --vehicles).")] = None,
    best_cache: Annotated[Optional[Path], typer.Option(help="holdout --leave-one-class-out: JSON cache of the optimizers' best per vehicle (default OUT/optimizers-best.json).")] = None,
    seed: SeedOpt = 0,
    json_out: JsonOpt = False,
    no_progress: NoProgressOpt = False,
) -> None:
    """Reproduce the original's experiments: a table (Markdown, JSON) and a figure each, beside the original's numbers."""
    from ..errors import InputError
    from ..report.experiments import write_experiment_figure
    from ..rl.config import DDPGConfig
    from ..runio import to_json
    from .common import command_line, parse_budget, run_folder

    if name not in EXPERIMENTS:
        raise InputError(f"unknown experiment {name!r}: {', '.join(EXPERIMENTS)}")
    for option, run in (("--box-run", box_run), ("--library-run", library_run), ("--two-thirds-run", two_thirds_run),
                        ("--original-run", original_run), ("--original-our-budget-run", original_our_budget_run)):
        if run is not None and not Path(run).exists():
            raise InputError(f"{option} {run}: no such run directory or policy file")
    if optimizer_budget is not None:
        parse_budget(optimizer_budget, "--optimizer-budget")
    chosen = {} if methods is None else {"optimizer_methods": tuple(m.strip() for m in methods.split(",") if m.strip())}
    budget = {} if optimizer_budget is None else {"optimizer_budget": optimizer_budget}
    agent_changes = DDPGConfig.parse_changes(set_ or [])
    progress = not no_progress
    if leave_one_class_out:  # its own loop of training runs (lidarplace.rl.loco)
        from .loco import loco_experiment

        loco_experiment(name, out, steps, vehicles if _given(ctx, "vehicles") else None, classes, best_cache, seed,
                        json_out, progress)
        return
    with run_folder(out, command_line()):
        result = _run_experiment(name, out, steps, box_run, library_run, two_thirds_run, original_run,
                                 original_our_budget_run, rows, evaluations, vehicles, vehicle, extra, config, ks,
                                 policy, lidar, normalisation, optimizer_budget, methods, refine, seed, chosen, budget,
                                 agent_changes, progress)
        figure = write_experiment_figure(out, result)
    if json_out:
        typer.echo(to_json(result))
        return
    console().print(result["markdown"])
    console().print(f"figure: {figure}")


EXPERIMENTS = ("table-4-1", "holdout", "sensitivity", "berens")
"""The experiments `lidarplace experiment` runs."""


def _run_experiment(name, out, steps, box_run, library_run, two_thirds_run, original_run, original_our_budget_run,
                    rows, evaluations, vehicles, vehicle, extra, config, ks, policy, lidar, normalisation,
                    optimizer_budget, methods, refine, seed, chosen, budget, agent_changes, progress) -> dict:
    from ..errors import InputError
    from ..rl import experiments

    if name == "table-4-1":
        runs = {"box": box_run, "library": library_run, "two-thirds": two_thirds_run, "original": original_run,
                "original-our-budget": original_our_budget_run}
        which = {} if rows is None else {"rows": tuple(r.strip() for r in rows.split(",") if r.strip())}
        result = experiments.table_4_1(out, steps=steps, runs=runs, evaluations=evaluations, seed=seed, progress=progress,
                                       agent_changes=agent_changes, **which, **budget, **chosen)
    elif name == "holdout":
        result = experiments.holdout(out, steps=steps, run=two_thirds_run, vehicles=vehicles, extra=extra,
                                     evaluations=evaluations, refine=refine, seed=seed, progress=progress, **budget, **chosen)
    elif name == "sensitivity":
        from ..rl.sensitivity import parse_configs, sensitivity

        try:
            k_values = tuple(int(k) for k in ks.split(",") if k.strip())
        except ValueError:
            raise InputError(f"--ks {ks!r}: expected whole numbers such as 1,2,3,4") from None
        result = sensitivity(out, parse_configs(config) if config else None, k_values, vehicles=vehicles,
                             vehicle=vehicle or "box", steps=steps, evaluations=evaluations, seed=seed,
                             agent_changes=agent_changes, progress=progress)
    elif name == "berens":
        from ..rl.berens import berens

        result = berens(out, vehicle=vehicle or "vehicle.audi.etron", policy=policy, lidar=lidar, normalisation=normalisation,
                        budget=optimizer_budget, evaluations=evaluations, refine=refine, seed=seed,
                        **({} if methods is None else {"methods": chosen["optimizer_methods"]}))
    else:
        raise InputError(f"unknown experiment {name!r}: {', '.join(EXPERIMENTS)}")
    return result
