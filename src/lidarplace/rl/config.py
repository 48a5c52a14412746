"""Every DDPG hyperparameter in one frozen config, with the original's value beside ours.

"Original" is the DDPG placement agent this project reproduces (the thesis built on Kim & Park's
LiDAR occupancy). Its text was not among the sources we could search, so only the facts restated in
the project's issue are known: 6000 sorted surface points, flattened through dense layers;
one-step episodes trained without a discount; Ornstein-Uhlenbeck noise decaying as
1 / (t / lambda + 1); Polyak-averaged targets with rate rho; a replay buffer of size D; Adam for both
networks; k = 4 on the test box. Where the original's number is not known we say so instead of
guessing, and give Lillicrap et al. (2016, the DDPG paper) for reference.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

from ..errors import InputError
from .networks import ACTORS, BOUNDS, FRAMES, NETWORKS


@dataclass(frozen=True)
class DDPGConfig:
    """Hyperparameters of the agent (the environment's own settings live in the env)."""

    # --- the problem ------------------------------------------------------------------------
    k: int = 4
    """Sensors placed per vehicle. Ours 4; original 4 (Table 4.1)."""
    n_points: int = 256
    """Surface points observed per vehicle. Ours 256: the per-point MLP over a batch is most of an
    update's cost on the CPU (batch 64: about 21 ms at 256 points, 50 ms at 512, 150 ms at 1024 on 2
    cores), and 256 area-uniform points (one per ~0.1 m^2 of a car) still outline roof, bonnet and boot;
    original 6000. Measured with 1,024 (2/3 of the library, 12,000 steps, 114 ms a step against 41):
    the held-out vehicles at 96.8% of the optimizers' best against 98.0% with 256. The fire truck's
    optimum sits on two 10 cm ladder rails that 256 points sample about 6 times (1,024: 22); it
    stayed at 89-90% either way."""

    # --- networks ---------------------------------------------------------------------------
    network: str = "pointnet"
    """Point encoder: pointnet (shared per-point MLP + max pooling) or dense (flattened sorted points).
    Ours pointnet; original dense."""
    actor: str = "dense"
    """Actor head: dense (k x 3 numbers from the whole vehicle's features) or pointer (each sensor a
    soft choice among the observed points; pointnet, the bounds frame and the env's action_frame =
    vehicle only). One trial on 2/3 of the library, stopped at 7,000 steps: the pointer reached 0.907
    on the training vehicles (dense: 0.931-0.936 after 12,000) and 91.8% of the optimizers' best on
    the held-out ones (dense: 95-97%). Ours dense; original dense."""
    point_widths: tuple[int, ...] = (32, 64, 128)
    """Widths of the shared per-point MLP (pointnet only). Ours (32, 64, 128); original: none (dense)."""
    actor_hidden: tuple[int, ...] = (256, 256)
    """Actor's dense layers after the encoder. Ours (256, 256); original: not found (Lillicrap et al. (400, 300))."""
    critic_hidden: tuple[int, ...] = (256, 256)
    """Critic's dense layers; the action joins after the first. Ours (256, 256); original: not found
    (Lillicrap et al. (400, 300), action at the second layer)."""
    action_joins: int = 1
    """Critic layer the action joins: 1 after the first (Lillicrap et al.), 0 at the input (TD3).
    Ours 1; original: not found."""
    critic_near_points: int = 0
    """Points nearest each sensor the critic reads as offsets in metres (0: none, the critic sees only
    the whole-vehicle features and the action). Needs the env's action_frame = vehicle. One trial
    with 32 on 2/3 of the library: 0.81-0.90 on eight training cars over steps 2,000-6,000, where
    the same run without reached 0.93; stopped there. Ours 0; original: none."""
    critic_near_widths: tuple[int, ...] = (32, 64)
    """Widths of the shared MLP over those offsets. Ours (32, 64); original: none."""
    point_frame: str = "bounds"
    """Point normalisation: bounds (the points' bounding box onto [-1, 1], like the action's placement
    bounds, plus the box size) or metres (divided by point_scale). Ours bounds; original: not found."""
    point_scale: float = 5.0
    """Metres that map to 1 in the network's input (sizes in the bounds frame; coordinates in metres).
    Ours 5.0; original: not found."""
    action_bound: str = "invert"
    """How the actor's action stays in [-1, 1]: invert (linear output, gradients inverted at the bounds,
    Hausknecht & Stone 2016) or tanh (squashed). A saturated tanh has no gradient, so a sensor pushed to
    the edge of the bounds stays there for good. Ours invert; original: not found (Lillicrap et al. tanh)."""
    shared_encoder: bool = True
    """Actor reads the critic's point features (detached) instead of its own encoder: halves the
    per-point work. Ours True; original False (two separate networks)."""

    # --- learning ---------------------------------------------------------------------------
    actor_lr: float = 1e-4
    """Adam learning rate of the actor. Ours 1e-4; original: not found (Lillicrap et al. 1e-4)."""
    critic_lr: float = 1e-3
    """Adam learning rate of the critic. Ours 1e-3; original: not found (Lillicrap et al. 1e-3)."""
    critic_weight_decay: float = 0.0
    """L2 weight decay of the critic's Adam. Ours 0; original: not found (Lillicrap et al. 1e-2)."""
    batch_size: int = 64
    """Transitions per update. Ours 64; original: not found (Lillicrap et al. 64)."""
    buffer_size: int = 20_000
    """D, the replay buffer's size in transitions (each holds n_points x 3 float32: 3 kB at 256 points).
    Ours 20,000 (all of a default training run); original: not found (Lillicrap et al. 1e6)."""
    rho: float = 0.005
    """Polyak rate of the target networks: target <- (1 - rho) target + rho online. Ours 0.005;
    original: not found (Lillicrap et al. tau = 0.001)."""
    gamma: float = 0.0
    """Discount. With one-step episodes the critic's target is the reward itself and the targets do not
    enter the loss. Ours 0; original: none (no discount, one-step episodes)."""
    learning_starts: int = 256
    """Steps of uniformly random actions that fill the buffer before the first update. Ours 256;
    original: not found."""
    permute_sensors: bool = True
    """Shuffle the k sensors of every sampled action before the critic learns it: identical sensors
    make %LO_k symmetric under their order, and the shuffle teaches the critic so (k! views of each
    transition; the environment gives every sensor the same LiDAR). Ours True; original: not found
    (no such augmentation in DDPG)."""
    actor_delay: int = 2
    """Critic updates per actor (and target) update: TD3's delayed policy updates (Fujimoto et al. 2018),
    so the actor follows a critic that has caught up. Ours 2; original: not found (DDPG 1)."""
    updates_per_step: int = 1
    """Gradient updates of both networks per environment step. Ours 1; original: not found (Lillicrap et al. 1)."""

    # --- exploration ------------------------------------------------------------------------
    ou_theta: float = 0.15
    """Ornstein-Uhlenbeck mean reversion. Ours 0.15; original: not found (Lillicrap et al. 0.15)."""
    ou_sigma: float = 0.3
    """Ornstein-Uhlenbeck diffusion (stationary std sigma / sqrt(2 theta - theta^2) = 0.57 with dt = 1,
    clipped to the action's [-1, 1]). Ours 0.3; original: not found (Lillicrap et al. 0.2)."""
    ou_dt: float = 1.0
    """Time step of the OU process; with one-step episodes one step is one vehicle. Ours 1.0; original: not found."""
    noise_decay: float = 5000.0
    """lambda of the noise scale 1 / (t / lambda + 1) (halved after lambda steps, a fifth after 20,000).
    Ours 5000; original: not found."""
    ou_reset_each_episode: bool = False
    """Reset the OU state at every episode. With one-step episodes a reset would leave only one OU
    increment (plain Gaussian noise), so the process runs on across episodes. Ours False; original: not found."""

    # --- runtime ----------------------------------------------------------------------------
    seed: int = 0
    """Seed of the network weights (torch), exploration noise and minibatches (numpy)."""
    torch_threads: int = 2
    """CPU threads torch uses while learning (the ray caster runs between updates, so both may use all cores)."""

    def __post_init__(self) -> None:
        problems = []
        if self.k < 1:
            problems.append(f"k must be >= 1, got {self.k}")
        if self.n_points < 1:
            problems.append(f"n_points must be >= 1, got {self.n_points}")
        if self.network not in NETWORKS:
            problems.append(f"network must be one of {', '.join(NETWORKS)}, got {self.network!r}")
        if self.actor not in ACTORS:
            problems.append(f"actor must be one of {', '.join(ACTORS)}, got {self.actor!r}")
        elif self.actor == "pointer" and (self.network != "pointnet" or self.point_frame != "bounds"):
            problems.append("the pointer actor needs network = pointnet and point_frame = bounds")
        if self.action_bound not in BOUNDS:
            problems.append(f"action_bound must be one of {', '.join(BOUNDS)}, got {self.action_bound!r}")
        if self.point_frame not in FRAMES:
            problems.append(f"point_frame must be one of {', '.join(FRAMES)}, got {self.point_frame!r}")
        if self.critic_near_points < 0:
            problems.append(f"critic_near_points must be >= 0, got {self.critic_near_points}")
        for name in ("point_widths", "actor_hidden", "critic_hidden", "critic_near_widths"):
            widths = getattr(self, name)
            if not widths or any(int(w) < 1 for w in widths):
                problems.append(f"{name} must be positive widths, got {widths}")
        if self.action_joins not in (0, 1):
            problems.append(f"action_joins must be 0 or 1, got {self.action_joins}")
        if len(self.critic_hidden) < 2:
            problems.append(f"critic_hidden needs at least two layers, got {self.critic_hidden}")
        for name in ("actor_lr", "critic_lr", "point_scale", "ou_dt", "noise_decay"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v) or (name == "noise_decay" and v == math.inf)):
                problems.append(f"{name} must be positive, got {v}")
        if not 0 < self.rho <= 1:
            problems.append(f"rho must be in (0, 1], got {self.rho}")
        if not 0 <= self.gamma < 1:
            problems.append(f"gamma must be in [0, 1), got {self.gamma}")
        for name in ("batch_size", "buffer_size", "torch_threads", "actor_delay"):
            if getattr(self, name) < 1:
                problems.append(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.learning_starts < 0 or self.updates_per_step < 0 or self.critic_weight_decay < 0:
            problems.append("learning_starts, updates_per_step and critic_weight_decay must be >= 0")
        if self.ou_theta < 0 or self.ou_sigma < 0:
            problems.append("ou_theta and ou_sigma must be >= 0")
        if problems:
            raise InputError("DDPG config: " + "; ".join(problems))

    def to_dict(self) -> dict:
        d = asdict(self)
        for name in ("point_widths", "actor_hidden", "critic_hidden", "critic_near_widths"):
            d[name] = list(d[name])
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "DDPGConfig":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise InputError(f"DDPG config: unknown keys {', '.join(unknown)}")
        d = dict(d)
        for name in ("point_widths", "actor_hidden", "critic_hidden", "critic_near_widths"):
            if name in d:
                d[name] = tuple(int(w) for w in d[name])
        return cls(**d)

    def replace(self, **changes) -> "DDPGConfig":
        return DDPGConfig.from_dict({**self.to_dict(), **changes})


ORIGINAL = dict(n_points=6000, network="dense", shared_encoder=False, gamma=0.0, k=4, point_frame="metres", action_bound="tanh",
                point_scale=1.0, actor_hidden=(400, 300), critic_hidden=(400, 300))
"""The original's setup as far as it is known (6000 points, dense, no discount, k = 4); widths, frame
and scale where not known are Lillicrap et al.'s and raw metres. ``DDPGConfig(**ORIGINAL)``."""
