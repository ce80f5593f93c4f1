"""What both learned baselines share.

The training env's settings, the env itself, the observation scale and the periodic
evaluation.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import pursuit_env
from agents.learned import observation_scale


@dataclass
class EnvArgs:
    """The training env and bookkeeping settings (each is a ``pursuit-train`` flag)."""

    scenario: str = "two_obstacles"
    """Scenario name or file."""
    pursuers: int = 3
    """Number of pursuers n."""
    evader: str = "random"
    """Scripted evader policy."""
    steps: int = 300_000
    """Joint environment steps to train for."""
    seed: int = 0
    """Seed of everything."""
    out: str = "runs/learned"
    """Output folder (checkpoint, config, curve)."""
    max_time: float = 120.0
    """Episode limit [s] during training."""
    reward_own_progress: float = 1.0
    """The env's individual shaping: reward per metre a pursuer closes on the evader."""
    reward_collision: float = 5.0
    """The env's penalty per contact a pursuer begins."""
    reward_clearance: float = 0.0
    """The env's per-step penalty for closing within ``clearance_margin`` of an obstacle
    or a teammate."""
    clearance_margin: float = 0.5
    """The gap [m] below which ``reward_clearance`` starts to apply."""
    reward_encirclement: float = 0.0
    """The env's shared reward per metre that max(d_e, 0) decreases (closing the hull)."""
    end_on_contact: bool = True
    """End a training episode at a pursuer's first contact (env ``end_on_contact``): a
    success needs zero contacts, and sliding along a wall is otherwise cheap."""
    obstacle_length: float = 1.0
    """Length [m] the offsets to the nearest obstacle points are divided by."""
    eval_every: int = 25_000
    """Joint env steps between evaluations (0: none)."""
    eval_episodes: int = 10
    """Episodes per evaluation (seeds 10000, 10001, ...)."""
    extra: dict[str, Any] = field(default_factory=dict)
    """Extra env keyword arguments."""


ENV_FIELDS = (
    "scenario",
    "pursuers",
    "evader",
    "steps",
    "seed",
    "out",
    "max_time",
    "eval_every",
    "eval_episodes",
    "reward_own_progress",
    "reward_collision",
    "reward_clearance",
    "clearance_margin",
    "reward_encirclement",
    "end_on_contact",
    "obstacle_length",
)
"""EnvArgs fields exposed as flags by both trainers."""


def make_env(args: EnvArgs) -> Any:
    """The training ParallelEnv: pursuers are agents, the evader is scripted."""
    return pursuit_env.parallel_env(
        scenario=args.scenario,
        n_pursuers=args.pursuers,
        evader_policy=args.evader,
        max_time=args.max_time,
        reward_own_progress=args.reward_own_progress,
        reward_collision=args.reward_collision,
        reward_clearance=args.reward_clearance,
        clearance_margin=args.clearance_margin,
        reward_encirclement=args.reward_encirclement,
        end_on_contact=args.end_on_contact,
        **args.extra,
    )


def scale_of(env: Any, args: EnvArgs) -> np.ndarray:
    """The fixed observation scale of ``env`` (10 m, v_max, a_max, ``obstacle_length``)."""
    p = env.unwrapped.params
    return observation_scale(
        p.n_pursuers,
        env.unwrapped.config.n_obstacle_obs,
        float(p.speed[0]),
        float(p.accel[0]),
        10.0,
        args.obstacle_length,
    )


def evaluate(
    policy: Callable[[np.ndarray], np.ndarray], args: EnvArgs, episodes: int, seed: int
) -> dict[str, float]:
    """Success rate and mean capture time [s] of a deterministic joint policy.

    ``policy(obs (n, D)) -> actions (n, 2)`` on raw observations. Success: captured with
    no pursuer contact (as Table I counts it; with ``end_on_contact`` a contact ends it).
    """
    env = make_env(args)
    wins, times = 0, []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        info: dict[str, Any] = {}
        while env.agents:
            names = list(env.agents)
            a = policy(np.stack([obs[x] for x in names]))
            obs, _, _, _, infos = env.step({x: a[i] for i, x in enumerate(names)})
            info = next(iter(infos.values()), info)
        c = info["collisions"]
        touched = c["pursuer_obstacle"] + c["pursuer_pursuer"] + c["pursuer_evader"]
        wins += info["outcome"] == "captured" and touched == 0
        if info["outcome"] == "captured":
            times.append(info["time"])
    return {
        "success_rate": wins / episodes,
        "capture_time": float(np.mean(times)) if times else float("nan"),
    }
