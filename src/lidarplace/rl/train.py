"""Training runs and the use of trained policies.

A run directory holds::

    config.json      what was asked (written first, checked on resume)
    checkpoint.pt    everything needed to resume (atomic; every ``checkpoint_every`` steps)
    policy.pt        the trained policy alone (small: what ``lidarplace place`` loads)
    tensorboard/     TensorBoard event files (reward, losses, noise scale, speed)
    curve.png        the training curve; its data is in result.json under ``curve``
    result.json      the outcome (written last)

Running ``train`` again on the same directory resumes from the checkpoint (and may extend
``steps``); a resumed run gives the same policy as an uninterrupted one.
"""

from __future__ import annotations

import csv
import logging
import math
import time
from dataclasses import dataclass, field
from fractions import Fraction
from importlib import resources
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..errors import InputError
from ..runio import atomic_path, begin_run, read_json, write_run
from ..vehicle import Vehicle, load_vehicle
from .config import DDPGConfig

log = logging.getLogger(__name__)

MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off", ".glb", ".gltf", ".dae")
"""Mesh files a --vehicles DIR contributes."""
CURVE_WINDOW = 100
"""Steps per point of the reward curve (the mean reward over each window)."""


# --- vehicles ------------------------------------------------------------------------------

@dataclass(frozen=True)
class VehicleSpec:
    """How to load one training vehicle: a library name or a mesh file with its import options."""

    spec: str
    """Library name or mesh path."""
    options: tuple[tuple[str, object], ...] = ()
    """Importer options (scale, up, forward) for a mesh path, from a manifest.csv."""

    def load(self) -> Vehicle:
        return load_vehicle(self.spec, **dict(self.options))

    def to_dict(self) -> dict:
        return {"spec": self.spec, "options": dict(self.options)}

    @classmethod
    def from_dict(cls, d: dict) -> "VehicleSpec":
        return cls(d["spec"], tuple(sorted(d.get("options", {}).items())))


def library_vehicles() -> list[str]:
    """The library's blueprint vehicles (the test box is not one of them)."""
    from .. import library

    return [n for n in library.names() if n != library.BOX]


def vehicles_in_dir(path: Path) -> list[VehicleSpec]:
    """Mesh files under ``path``: the rows of its manifest.csv when it has one (with their scale and
    axes), else every mesh file (importer defaults)."""
    manifest = path / "manifest.csv"
    if manifest.is_file():
        with manifest.open(newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
        out = []
        for row in rows:
            opts = {}
            if row.get("scale_to_m"):
                opts["scale"] = float(row["scale_to_m"])
            if row.get("up_axis"):
                opts["up"] = row["up_axis"].strip()
            if row.get("length_axis"):
                axis = row["length_axis"].strip()
                opts["forward"] = axis  # an axis without a sign: the importer guesses the front from the shape
            out.append(VehicleSpec(str(path / row["path"]), tuple(sorted(opts.items()))))
        return out
    files = sorted(p for p in path.rglob("*") if p.suffix.lower() in MESH_SUFFIXES and p.is_file())
    return [VehicleSpec(str(p)) for p in files]


def resolve_vehicles(text: str) -> list[VehicleSpec]:
    """Comma-separated parts, each ``library`` (its 34 blueprints), a directory of meshes (its
    manifest.csv rows, else every mesh file) or one library name / mesh path; repeats dropped."""
    text = text.strip()
    parts = [part.strip() for part in text.split(",") if part.strip()]
    if not parts:
        raise InputError("--vehicles: give `library`, a directory of meshes, or NAME,NAME,...")
    specs: list[VehicleSpec] = []
    for part in parts:
        if part == "library":
            specs += [VehicleSpec(n) for n in library_vehicles()]
        elif Path(part).is_dir():
            found = vehicles_in_dir(Path(part))
            if not found:
                raise InputError(f"--vehicles {part}: no mesh files ({', '.join(MESH_SUFFIXES)}) in the directory")
            specs += found
        else:
            specs.append(VehicleSpec(part))
    return list(dict.fromkeys(specs))


def parse_fraction(text: str | float) -> float:
    """``1/3``, ``0.25`` or ``0`` -> a fraction in [0, 1)."""
    try:
        value = float(Fraction(str(text).strip()))
    except (ValueError, ZeroDivisionError):
        raise InputError(f"--holdout {text!r}: expected a fraction such as 1/3 or 0.25") from None
    if not 0 <= value < 1:
        raise InputError(f"--holdout {text!r}: must be at least 0 and below 1")
    return value


def split_holdout(specs: Sequence[VehicleSpec], fraction: float, seed: int) -> tuple[list[VehicleSpec], list[VehicleSpec]]:
    """(training, held out): a seeded random ``fraction`` of the vehicles is held out (at least one trains)."""
    n_hold = min(len(specs) - 1, int(math.floor(fraction * len(specs) + 0.5)))
    if n_hold <= 0:
        return list(specs), []
    order = np.random.default_rng(seed).permutation(len(specs))
    held = set(order[:n_hold].tolist())
    return [s for i, s in enumerate(specs) if i not in held], [s for i, s in enumerate(specs) if i in held]


def augment_specs(train_specs: Sequence[VehicleSpec], count: int, seed: int) -> list[VehicleSpec]:
    """``count`` random variants of the library blueprints among ``train_specs`` (none of a held-out
    vehicle, so the held-out ones stay unseen), cycling through them, seeded by ``seed``."""
    if count <= 0:
        return []
    from .. import library

    bases = [s.spec for s in train_specs if s.spec in library.names() and s.spec != library.BOX]
    if not bases:
        raise InputError("--augment varies library blueprints: the training vehicles hold none "
                         "(add `library` or blueprint names to --vehicles)")
    return [VehicleSpec(name) for name in library.variant_names(bases, count, seed)]


# --- the run -------------------------------------------------------------------------------

@dataclass(frozen=True)
class TrainConfig:
    """One training run: which vehicles, the environment, the agent and the bookkeeping."""

    vehicles: str = "library"
    """What --vehicles said: library, a directory, or NAME,... ."""
    holdout: float = 1 / 3
    """Fraction of the vehicles held out of training (seeded split)."""
    augment: int = 0
    """Random variants (:func:`lidarplace.library.variant`) of the training set's library blueprints
    added to the training vehicles after the split, seeded by the run's seed; never held out.
    Measured (2/3 of the library + 200 variants, 16,000 steps, plain snapping): the 21 held-out
    vehicles at 95.8% of the optimizers' best against 96.3% without, the ambulance 85.1% against
    92.6%, so 0 by default."""
    steps: int = 10_000
    """Environment steps (one placement each) in all."""
    lidar: str = "thesis"
    """LiDAR preset of every sensor."""
    snap: str = "candidate"
    """Action to mounts: candidate (nearest 5 cm mount candidate) or surface (nearest surface point); see env.py."""
    regions: tuple[str, ...] | None = ("roof",)
    """Surface regions allowed (None: every region of the outer surface)."""
    turn: float = 0.5
    """Probability that an episode shows the vehicle turned 180 degrees about z (see env.py): a
    policy that has seen both ways round places on a mesh whose front is at -x as well."""
    climb: float = 0.2
    """Metres: a sensor snapped to the foot of a step within this radius moves onto it (see env.py;
    0: plain snapping, as the original). Measured (2/3 of the library, 12,000 steps): the 21
    held-out vehicles at 98.0% of the optimizers' best against 96.3% with plain snapping, the
    ambulance 98.5% against 92.6%; 0.3 m gives the same mean and moves the fire truck's sensors
    off its ladder (87.2%)."""
    action_frame: str = "placement"
    """The box the action's [-1, 1] spans: placement (the allowed surface's) or vehicle (its bounding box, the points' frame); see env.py."""
    agent: DDPGConfig = field(default_factory=DDPGConfig)
    """The agent's hyperparameters (k, point count and seed among them)."""
    checkpoint_every: int = 500
    """Steps between checkpoints."""
    eval_every: int = 500
    """Steps between scorings of the greedy policy for the curve (0: only at the end)."""
    eval_vehicles: int = 0
    """Training vehicles (the first ones) the greedy policy is scored on, one point sample each (0: all of them)."""
    workers: int = 1
    """Ray actors computing rewards while the learner updates (1: serial; see lidarplace.rl.rollouts)."""
    keep: str = "best"
    """Which weights become policy.pt: best (the greedy policy that scored highest on the training
    vehicles at the evaluations: DDPG's score swings from one evaluation to the next) or last."""

    def __post_init__(self) -> None:
        if self.steps < 1:
            raise InputError(f"--steps must be at least 1, got {self.steps}")
        if self.augment < 0:
            raise InputError(f"--augment must be at least 0, got {self.augment}")
        if self.action_frame not in ("vehicle", "placement"):
            raise InputError(f"--action-frame must be vehicle or placement, got {self.action_frame!r}")
        if self.checkpoint_every < 1 or self.eval_every < 0 or self.eval_vehicles < 0:
            raise InputError("checkpoint_every must be >= 1, eval_every and eval_vehicles >= 0")
        if self.action_frame != "vehicle" and (self.agent.actor == "pointer" or self.agent.critic_near_points > 0):
            raise InputError("the pointer actor and a critic that reads the points near each sensor place "
                             "sensors in the points' frame: they need --action-frame vehicle")
        if not 0.0 <= self.climb < 5.0:
            raise InputError(f"--climb is a radius in metres in [0, 5), got {self.climb}")
        if not 0.0 <= self.turn <= 1.0:
            raise InputError(f"--turn is a probability in [0, 1], got {self.turn}")
        if self.workers < 1:
            raise InputError(f"--workers must be at least 1, got {self.workers}")
        if self.keep not in ("best", "last"):
            raise InputError(f"--keep must be best or last, got {self.keep!r}")

    def to_dict(self) -> dict:
        return {"vehicles": self.vehicles, "holdout": self.holdout, "augment": self.augment, "steps": self.steps, "lidar": self.lidar,
                "snap": self.snap, "regions": None if self.regions is None else list(self.regions),
                "action_frame": self.action_frame, "turn": self.turn, "climb": self.climb, "agent": self.agent.to_dict(),
                "checkpoint_every": self.checkpoint_every, "eval_every": self.eval_every,
                "eval_vehicles": self.eval_vehicles, "keep": self.keep, **({"workers": self.workers} if self.workers > 1 else {})}

    def same_run(self) -> dict:
        """The settings a resumed run must share with the original (steps may grow)."""
        d = self.to_dict()
        d.pop("steps")
        return d


def make_env(specs: Sequence[VehicleSpec], cfg: TrainConfig):
    from .env import LidarPlacementEnv

    return LidarPlacementEnv([s.load() for s in specs], k=cfg.agent.k, n_points=cfg.agent.n_points,
                             lidar=cfg.lidar, snap=cfg.snap, regions=cfg.regions, action_frame=cfg.action_frame, turn=cfg.turn, climb=cfg.climb)


def greedy_scores(agent, env, indices: Sequence[int], seed: int) -> list[float]:
    """%LO_k of the deterministic policy on the env's vehicles ``indices``, one fresh point sample
    each from ``seed`` (the env's own random state is not touched)."""
    from .env import observe

    rng = np.random.default_rng(seed)
    out = []
    for i in indices:
        obs = observe(env.vehicles[i], env.n_points, rng)
        mounts = env.mounts(i, agent.predict(obs))
        out.append(env.evaluator(i).evaluate(mounts, check=False, occlude_bodies=env.occlude_bodies).score)
    return out


def _curve(agent) -> dict:
    r = np.asarray(agent.rewards, dtype=np.float64)
    n = len(r) // CURVE_WINDOW
    means = r[: n * CURVE_WINDOW].reshape(n, CURVE_WINDOW).mean(axis=1) if n else np.zeros(0)
    greedy = agent.log.get("greedy", [])
    return {
        "window": CURVE_WINDOW,
        "steps": [(i + 1) * CURVE_WINDOW for i in range(n)],
        "reward_mean": [float(x) for x in means],
        "greedy_steps": [int(s) for s, _ in greedy],
        "greedy_score": [float(v) for _, v in greedy],
        "losses": [list(row) for row in agent.losses],
    }


def plot_curve(curve: dict, path: Path, title: str) -> None:
    """The training curve as a PNG (matplotlib, Agg back end), written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
    ax.plot(curve["steps"], curve["reward_mean"], label=f"reward with exploration (mean of {curve['window']} steps)")
    if curve["greedy_steps"]:
        ax.plot(curve["greedy_steps"], curve["greedy_score"], "o-", label="policy without exploration noise")
    ax.set_xlabel("environment steps (placements)")
    ax.set_ylabel("%LO_k")
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    ax.set_title(title)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def train(out_dir: str | Path, cfg: TrainConfig, progress: bool = True,
          on_step: Callable[[dict], None] | None = None) -> dict:
    """Train (or resume) the run in ``out_dir``; returns result.json's content."""
    from .ddpg import DDPG

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    checkpoint = out / "checkpoint.pt"
    specs = resolve_vehicles(cfg.vehicles)
    train_specs, held_specs = split_holdout(specs, cfg.holdout, cfg.agent.seed)
    train_specs += augment_specs(train_specs, cfg.augment, cfg.agent.seed)
    config = {"command": "train", **cfg.to_dict(), "train_vehicles": [s.to_dict() for s in train_specs],
              "holdout_vehicles": [s.to_dict() for s in held_specs]}

    if checkpoint.is_file():
        old = read_json(out / "config.json", kind=dict) if (out / "config.json").is_file() else None
        if old is not None:
            bookkeeping = ("command", "steps", "train_vehicles", "holdout_vehicles", "checkpoint_every", "eval_every",
                           "eval_vehicles", "keep")
            old_cfg = {"augment": 0, "climb": 0.0, **{k: v for k, v in old.items() if k not in bookkeeping}}  # runs from before --augment and --climb
            new_cfg = {k: v for k, v in cfg.same_run().items() if k not in bookkeeping}
            diff = sorted(k for k in set(old_cfg) | set(new_cfg) if old_cfg.get(k) != new_cfg.get(k))
            if diff or old.get("train_vehicles") != config["train_vehicles"]:
                what = ", ".join(diff) if diff else "train_vehicles"
                raise InputError(f"{out}: holds a run with other settings ({what}); resume it as it was or use another --out")
        agent = DDPG.load(checkpoint)
        log.info("resuming %s at step %d of %d", out, agent.steps, cfg.steps)
    else:
        agent = None
    begin_run(out, config)  # a result.json of other settings moves aside: the folder agrees with itself

    env = make_env(train_specs, cfg)
    if agent is None:
        agent = DDPG(cfg.agent, meta={"env": env.describe(), "train_vehicles": [v.name for v in env.vehicles],
                                      "holdout_vehicles": [s.spec for s in held_specs], "vehicles": cfg.vehicles})
    eval_indices = list(range(min(cfg.eval_vehicles or len(env.vehicles), len(env.vehicles))))
    best_snapshot = out / "best.pt"

    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(log_dir=str(out / "tensorboard"), purge_step=agent.steps + 1 if agent.steps else None)
    timing = agent.log.setdefault("timing", {"env_seconds": 0.0, "update_seconds": 0.0, "wall_seconds": 0.0})
    window: list[float] = []
    t_start = time.perf_counter()
    wall_before = timing["wall_seconds"]
    bar = _progress(progress)

    def checkpoint_now() -> None:
        timing["wall_seconds"] = wall_before + time.perf_counter() - t_start
        agent.save(checkpoint)

    def callback(a, report: dict):
        step = report["step"]
        timing["env_seconds"] += report["env_seconds"]
        timing["update_seconds"] += report["update_seconds"]
        window.append(report["reward"])
        if step % 10 == 0 or step == cfg.steps:
            writer.add_scalar("reward/mean10", float(np.mean(window)), step)
            window.clear()
            if not math.isnan(report["critic_loss"]):
                writer.add_scalar("loss/critic", report["critic_loss"], step)
                writer.add_scalar("loss/actor", report["actor_loss"], step)
            writer.add_scalar("explore/noise_scale", report["noise_scale"], step)
            writer.add_scalar("speed/env_ms", report["env_seconds"] * 1e3, step)
            writer.add_scalar("speed/update_ms", report["update_seconds"] * 1e3, step)
        if (cfg.eval_every and step % cfg.eval_every == 0) or step == cfg.steps:
            score = float(np.mean(greedy_scores(a, env, eval_indices, seed=cfg.agent.seed + 1)))
            a.log.setdefault("greedy", []).append([step, score])
            writer.add_scalar("reward/greedy", score, step)
            if score > a.log.get("best", [0, -1.0])[1]:
                a.save(best_snapshot, training=False)
                a.log["best"] = [step, score]
        if step % cfg.checkpoint_every == 0 or step == cfg.steps:
            checkpoint_now()
        if bar is not None:
            bar.update(step, report["reward"])
        if on_step is not None:
            on_step(report)

    try:
        if bar is not None:
            bar.start(agent.steps, cfg.steps)
        if cfg.workers > 1:  # parallel rewards on Ray actors (lidarplace.rl.rollouts)
            from .rollouts import RolloutPool, env_kwargs, learn_parallel

            pool = RolloutPool([s.to_dict() for s in train_specs], env_kwargs(cfg), cfg.workers)
            try:
                learn_parallel(agent, env, cfg.steps, callback, pool, (cfg.checkpoint_every, cfg.eval_every))
            finally:
                pool.close()
        else:
            agent.learn(env, cfg.steps, callback)
    except KeyboardInterrupt:
        checkpoint_now()
        raise
    finally:
        if bar is not None:
            bar.stop()
        writer.close()
    best_step, best_score = agent.log.get("best", [agent.steps, -1.0])
    last_score = agent.log["greedy"][-1][1] if agent.log.get("greedy") else -1.0
    if cfg.keep == "best" and best_snapshot.is_file() and best_score > last_score:
        kept = DDPG.load(best_snapshot)
        kept.save(out / "policy.pt", training=False)
    else:
        kept, best_step = agent, agent.steps
        agent.save(out / "policy.pt", training=False)

    curve = _curve(agent)
    plot_curve(curve, out / "curve.png", f"DDPG on {len(train_specs)} vehicle(s), k = {cfg.agent.k}")
    final_train = greedy_scores(kept, env, eval_indices, seed=cfg.agent.seed + 2)
    result = {
        "kind": "train",
        "steps": agent.steps,
        "updates": agent.updates,
        "train_vehicles": [v.name for v in env.vehicles],
        "holdout_vehicles": [s.spec for s in held_specs],
        "final_greedy": {"train_mean": float(np.mean(final_train)),
                         "per_vehicle": {env.vehicles[i].name: float(s) for i, s in zip(eval_indices, final_train)}},
        "curve": curve,
        "timings": {**timing, "steps_per_second": agent.steps / max(timing["wall_seconds"], 1e-9)},
        "policy": "policy.pt",
        "policy_step": int(best_step),
        "checkpoint": "checkpoint.pt",
        "agent": agent.config.to_dict(),
        "env": env.describe(),
    }
    write_run(out, config, result)
    return read_json(out / "result.json")


class _progress:
    """A rich progress bar over training steps (None when disabled)."""

    def __new__(cls, enabled: bool):
        if not enabled:
            return None
        return super().__new__(cls)

    def __init__(self, enabled: bool):
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        self._p = Progress(TextColumn("training"), BarColumn(), MofNCompleteColumn(),
                           TextColumn("reward {task.fields[reward]:.3f}"), TimeRemainingColumn(), transient=True)
        self._task = None

    def start(self, done: int, total: int) -> None:
        self._p.start()
        self._task = self._p.add_task("train", total=total, completed=done, reward=float("nan"))

    def update(self, step: int, reward: float) -> None:
        self._p.update(self._task, completed=step, reward=reward)

    def stop(self) -> None:
        self._p.stop()


# --- using a policy ------------------------------------------------------------------------

DEFAULT_POLICY = "default"
"""--policy value naming the policy shipped with the package."""


def default_policy_path() -> Path:
    return Path(str(resources.files("lidarplace") / "data" / "policies" / "default" / "policy.pt"))


def policy_path(spec: str | Path) -> Path:
    """The policy file of ``default``, a run directory (its policy.pt, else checkpoint.pt) or a file."""
    if str(spec) == DEFAULT_POLICY:
        path = default_policy_path()
        if not path.is_file():
            raise InputError("no default policy in this build (data/policies/default/policy.pt); "
                             "train one with `lidarplace train` and pass --policy RUN_DIR")
        return path
    path = Path(spec)
    if path.is_dir():
        for name in ("policy.pt", "checkpoint.pt"):
            if (path / name).is_file():
                return path / name
        raise InputError(f"{path}: no policy.pt or checkpoint.pt (not a finished or started training run)")
    if not path.exists():
        raise InputError(f"--policy {spec}: no such run directory or policy file")
    return path


def load_policy(spec: str | Path, k: int | None = None, n_points: int | None = None):
    """A trained agent from ``default``, a run directory or a policy file, refusing one made for
    another k or point count (InputError naming the mismatch)."""
    from .ddpg import DDPG

    return DDPG.load(policy_path(spec), k=k, n_points=n_points)


def policy_env(agent, vehicle: Vehicle, lidar: str | None = None, climb: float | None = None):
    """A one-vehicle environment with the settings the policy was trained with (``climb``: another
    climb radius, metres, instead of the policy's own)."""
    from .env import LidarPlacementEnv

    env_meta = agent.meta.get("env", {})
    return LidarPlacementEnv(
        [vehicle], k=agent.config.k, n_points=agent.config.n_points,
        lidar=lidar or env_meta.get("lidar", {}).get("name", "thesis"),
        snap=env_meta.get("snap", "candidate"), regions=env_meta.get("regions", ("roof",)),
        spacing=env_meta.get("spacing", 0.05),
        # Policies from before the option learned in the placement frame.
        action_frame=env_meta.get("action_frame", "placement"),
        climb=env_meta.get("climb", 0.0) if climb is None else climb,  # before the option: plain snapping
    )


def place(agent, vehicle: Vehicle, seed: int = 0, lidar: str | None = None, env=None, climb: float | None = None) -> dict:
    """One forward pass of the policy on a fresh point sample of ``vehicle``, then a full evaluation.

    env : a :func:`policy_env` of this vehicle to reuse (its search space and ray-cast scene);
    lidar, climb : instead of the policy's own (see :func:`policy_env`), when no env is given.
    Returns mounts, score, the Evaluation and inference seconds (the forward pass alone).
    """
    from .env import observe

    env = env or policy_env(agent, vehicle, lidar, climb)
    obs = observe(vehicle, agent.config.n_points, np.random.default_rng(seed))
    t0 = time.perf_counter()
    action = agent.predict(obs)
    t1 = time.perf_counter()
    mounts = env.mounts(0, action)
    t2 = time.perf_counter()
    evaluation = env.evaluator(0).evaluate(mounts, check=False, occlude_bodies=True)
    return {"mounts": mounts, "score": evaluation.score, "evaluation": evaluation, "action": action,
            "inference_seconds": t1 - t0, "mapping_seconds": t2 - t1, "env": env}


__all__ = ["TrainConfig", "VehicleSpec", "load_policy", "place", "policy_path", "resolve_vehicles",
           "split_holdout", "train"]
