"""`lidarplace train`, `lidarplace place`, `lidarplace experiment`: the DDPG placement policy."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from . import app
from .common import (
    ForwardOpt, JsonOpt, LidarOpt, NoProgressOpt, OutOpt, ScaleOpt, SeedOpt, UnitsOpt, UpOpt, VehicleOpt, console, import_options, mounts_table,
)

KOpt = Annotated[int, typer.Option("--k", "-k", min=1, help="Number of sensors.")]


@app.command()
def train(
    ctx: typer.Context,
    out: Annotated[Path, typer.Option("--out", "-o", help="Run directory (checkpoints, TensorBoard logs, curve, result.json); an existing run resumes.")],
    vehicles: Annotated[str, typer.Option(help="Training vehicles: `library`, a directory of meshes, or NAME,NAME,...")] = "library",
    holdout: Annotated[str, typer.Option(help="Fraction of the vehicles held out of training, e.g. 1/3 (seeded split).")] = "1/3",
    augment: Annotated[int, typer.Option(help="Random variants of the training library blueprints added to training (other sizes, roofs, roof fittings; never held out).")] = 0,
    k: KOpt = 4,
    steps: Annotated[int, typer.Option(help="Environment steps (placements) in all.")] = 10_000,
    points: Annotated[Optional[int], typer.Option("--points", help="Surface points observed per vehicle (default: the agent config's).")] = None,
    network: Annotated[str, typer.Option(help="Point encoder: pointnet or dense (the original's flattened points).")] = "pointnet",
    lidar: LidarOpt = "thesis",
    snap: Annotated[str, typer.Option(help="Action to mounts: candidate (nearest 5 cm mount candidate) or surface (nearest surface point).")] = "candidate",
    region: Annotated[Optional[list[str]], typer.Option("--region", help="Surface region sensors may go (roof, bonnet, boot, front, rear, left, right, front_bumper, rear_bumper, or all); repeatable. Default: roof.")] = None,
    action_frame: Annotated[str, typer.Option(help="Box the action spans: placement (the allowed surface's bounding box) or vehicle (its own, the observed points' frame).")] = "placement",
    turn: Annotated[float, typer.Option(help="Probability that an episode shows the vehicle turned 180 degrees (front to back).")] = 0.5,
    climb: Annotated[float, typer.Option(help="Metres: a sensor snapped to the foot of a higher roof part within this radius moves onto it (0: plain snapping).")] = 0.2,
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
    from ..rl.config import DDPGConfig
    from ..rl.train import TrainConfig, parse_fraction
    from ..runio import to_json
    from .common import command_line, run_folder

    changes = _parse_set(set_ or [])
    for option, name, value in (("--k", "k", k), ("--network", "network", network), ("--seed", "seed", seed),
                                ("--points", "n_points", points)):
        _merge_option(ctx, changes, option, name, value)
    agent = DDPGConfig().replace(**changes)
    regions = ("roof",) if not region else (None if "all" in region else tuple(region))
    cfg = TrainConfig(vehicles=vehicles, holdout=parse_fraction(holdout), augment=augment, steps=steps, lidar=lidar, snap=snap,
                      regions=regions, action_frame=action_frame, turn=turn, climb=climb, agent=agent, checkpoint_every=checkpoint_every, eval_every=eval_every, keep=keep, workers=workers)
    with run_folder(out, command_line()):
        result = _train_reporting(out, cfg, progress=not no_progress)
    if json_out:
        typer.echo(to_json({k: v for k, v in result.items() if k != "curve"}))
        return
    t = result["timings"]
    con = console()
    if result.get("resumed_from") is not None:
        con.print(f"resumed the run in {out} at step {result['resumed_from']}")
    con.print(f"trained {result['steps']} steps on {len(result['train_vehicles'])} vehicle(s) "
              f"({t['steps_per_second']:.1f} steps/s); held out {len(result['holdout_vehicles'])}")
    con.print(f"greedy %LO_{cfg.agent.k} on the training vehicles: [bold]{result['final_greedy']['train_mean']:.4f}[/bold] "
              f"(policy.pt: the weights of step {result['policy_step']})")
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
    refine_method: Annotated[str, typer.Option(help="Optimizer for --refine.")] = "local",
    refine_budget: Annotated[str, typer.Option(help="Budget of --refine: evaluations, Ns seconds, or both.")] = "300000,60s",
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
    """Place k sensors on a vehicle with a trained policy: one forward pass, then a full evaluation."""
    import contextlib

    from ..rl.train import load_policy, place as run_place, policy_path
    from ..runio import check_out_dir, to_json, vehicle_record, write_run
    from .common import command_line, load_vehicle_cli, parse_budget, run_folder

    if out is not None:
        check_out_dir(out)
    if refine:
        parse_budget(refine_budget, "--refine-budget")
    path = policy_path(policy)
    agent = load_policy(policy, k=k, n_points=points)
    veh = load_vehicle_cli(vehicle, scale, units, up, forward)
    with run_folder(out, command_line()) if out is not None else contextlib.nullcontext():
        placed = run_place(agent, veh, seed=seed, lidar=lidar, climb=climb)
        _warn_overlap(placed)
        data = {
            "vehicle": veh.name, "policy": str(path), "k": agent.config.k, "n_points": agent.config.n_points,
            "score": placed["score"], "mounts": [m.to_dict() for m in placed["mounts"]],
            "inference_ms": placed["inference_seconds"] * 1e3, "lidar": placed["env"].lidar.name,
            "climb": placed["env"].climb,
        }
        if refine:
            from ..rl.refine import refine_placement

            refined = refine_placement(placed["env"], placed["mounts"], method=refine_method, budget=refine_budget, seed=seed)
            data["refined"] = refined
        if out is not None:
            config = {"command": "place", "vehicle": vehicle, "policy": policy, "policy_file": str(path), "k": k,
                      "points": points, "refine": refine, "refine_method": refine_method, "refine_budget": refine_budget,
                      "lidar": lidar, "climb": climb, "import": import_options(scale, units, up, forward), "seed": seed}
            record = vehicle_record(veh, import_options(scale, units, up, forward))
            write_run(out, config, {"kind": "place", **data, "vehicle": record,
                                    "evaluation": placed["evaluation"].to_dict()})
    if json_out:
        typer.echo(to_json(data))
        return
    _print_place(data)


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
    con.print(mounts_table(data["mounts"], f"{data['k']} sensors on {data['vehicle']} by policy {data['policy']}"))
    con.print(f"score %LO_{data['k']} = [bold]{data['score']:.5f}[/bold]   forward pass {data['inference_ms']:.1f} ms")
    if "refined" in data:
        r = data["refined"]
        con.print(mounts_table(r["mounts"], f"refined ({r['method']}, {r['evaluations']} cached and "
                                            f"{r['full_evaluations']} full evaluations)"))
        con.print(f"refined %LO_{data['k']} = [bold]{r['score']:.5f}[/bold]")


@app.command()
def experiment(
    name: Annotated[str, typer.Argument(help="table-4-1 (the test box, k = 4) or holdout (the held-out third of the library).")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Directory for the tables (Markdown, JSON) and the training runs.")],
    steps: Annotated[int, typer.Option(help="Training steps of each policy the experiment trains itself.")] = 10_000,
    box_run: Annotated[Optional[Path], typer.Option(help="Policy trained on the box (else trained into OUT/train-box).")] = None,
    library_run: Annotated[Optional[Path], typer.Option(help="Policy trained on all library vehicles (else OUT/train-library).")] = None,
    two_thirds_run: Annotated[Optional[Path], typer.Option(help="Policy trained on 2/3 of the library (else OUT/train-two-thirds).")] = None,
    evaluations: Annotated[int, typer.Option(help="Evaluations per policy (fresh point samples).")] = 20,
    vehicles: Annotated[str, typer.Option(help="holdout: the vehicle set split 2/3 : 1/3 (library, DIR or NAME,...).")] = "library",
    extra: Annotated[Optional[str], typer.Option(help="holdout: more unseen vehicles (DIR of meshes or NAME,...), e.g. ../shared/vehicles.")] = None,
    optimizer_budget: Annotated[str, typer.Option(help="Budget of each optimizer run for the 'optimizers' best' column.")] = "30s",
    methods: Annotated[Optional[str], typer.Option(help="Optimizers for the 'optimizers' best' column, comma-separated "
                                                         "(default: greedy,ga,cmaes,milp for table-4-1; greedy,milp for holdout).")] = None,
    refine: Annotated[bool, typer.Option("--refine/--no-refine", help="holdout: also the refined placements.")] = True,
    seed: SeedOpt = 0,
    json_out: JsonOpt = False,
    no_progress: NoProgressOpt = False,
) -> None:
    """Reproduce the original's experiments; tables beside the original's numbers and the optimizers' best."""
    from ..errors import InputError
    from ..runio import to_json
    from .common import command_line, parse_budget, run_folder

    if name not in ("table-4-1", "holdout"):
        raise InputError(f"unknown experiment {name!r}: table-4-1 or holdout")
    for option, run in (("--box-run", box_run), ("--library-run", library_run), ("--two-thirds-run", two_thirds_run)):
        if run is not None and not Path(run).exists():
            raise InputError(f"{option} {run}: no such run directory or policy file")
    parse_budget(optimizer_budget, "--optimizer-budget")
    chosen = {} if methods is None else {"optimizer_methods": tuple(m.strip() for m in methods.split(",") if m.strip())}
    with run_folder(out, command_line()):
        result = _run_experiment(name, out, steps, box_run, library_run, two_thirds_run, evaluations, vehicles, extra,
                                 optimizer_budget, refine, seed, not no_progress, chosen)
    if json_out:
        typer.echo(to_json(result))
        return
    console().print(result["markdown"])


def _run_experiment(name, out, steps, box_run, library_run, two_thirds_run, evaluations, vehicles, extra,
                    optimizer_budget, refine, seed, progress, chosen) -> dict:
    from ..rl import experiments

    no_progress = not progress
    if name == "table-4-1":
        result = experiments.table_4_1(out, steps=steps, runs={"box": box_run, "library": library_run, "two-thirds": two_thirds_run},
                                       evaluations=evaluations, optimizer_budget=optimizer_budget, seed=seed,
                                       progress=not no_progress, **chosen)
    elif name == "holdout":
        result = experiments.holdout(out, steps=steps, run=two_thirds_run, vehicles=vehicles, extra=extra,
                                     evaluations=evaluations, optimizer_budget=optimizer_budget, refine=refine,
                                     seed=seed, progress=not no_progress, **chosen)
    return result
