"""A new reward term in one file, and MAPPO trained on it.

The term pays the pursuers for closing the largest angular gap around each evader: the
widest angle, seen from the evader, between two neighbouring pursuers' bearings. A gap
below pi means the evader is encircled, so this shapes for the paper's encirclement
without touching the package. It keeps the previous step's gap (``measure``), so it
is potential-based: it pays for change, not for a state.

Usage::

    python examples/custom_reward.py                    # 4,096 steps, a few seconds
    python examples/custom_reward.py --steps 200000 --out runs/angular_gap

The run writes ``mappo.pt``, ``config.json`` and ``curve.csv`` like ``pursuit-train
--algo mappo`` (the term is recorded by name in ``config.json``).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import numpy as np

import pursuit_env
from pursuit_env.rules import RewardTerm, Step


class AngularGap(RewardTerm):
    """Team: ``weight`` per radian that the largest angular gap round each evader closes."""

    kind = "team"  # (N, m) values: the pursuers share them, each evader gets minus its own

    def measure(self, s: Step) -> np.ndarray:
        """``(N, m)`` the largest gap [rad] between the pursuers' bearings round each evader."""
        n = s.n
        rel = s.positions[:, :n, None, :] - s.positions[:, None, n:, :]  # (N, n, m, 2)
        bearing = np.sort(np.arctan2(rel[..., 1], rel[..., 0]), axis=1)  # (N, n, m)
        wrap = bearing[:, :1] + 2.0 * math.pi  # the gap from the last bearing round to the first
        return np.diff(bearing, axis=1, append=wrap).max(axis=1)

    def value(self, s: Step, before: Any, now: Any) -> np.ndarray:
        """``weight * (gap before - gap now)``: positive when the hull closes round it."""
        return self.weight * (before - now)


def main(argv: list[str] | None = None) -> Path:
    """Train MAPPO pursuers with the term added to the defaults; returns the run folder."""
    from training.mappo import MAPPOArgs, train

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=4096, help="env steps to train (default 4096)")
    ap.add_argument("--weight", type=float, default=0.5, help="reward per radian (default 0.5)")
    ap.add_argument("--out", default="runs/custom_reward", help="run folder")
    ap.add_argument("--seed", type=int, default=0, help="seed of everything (default 0)")
    a = ap.parse_args(argv)
    args = MAPPOArgs(
        scenario="two_obstacles",
        pursuers=3,
        evader="gp",
        steps=a.steps,
        seed=a.seed,
        out=a.out,
        num_envs=16,
        n_steps=64,
        eval_every=0,
        # the built-in terms the reward_* weights select, then the new one
        extra={"reward_terms": ("defaults", AngularGap(a.weight))},
    )
    out = train(args, progress=True)
    env = pursuit_env.parallel_env(
        scenario="two_obstacles", n_pursuers=3, evader_policy="gp",
        reward_terms=("defaults", AngularGap(a.weight)),
    )  # fmt: skip
    print(f"trained {a.steps} steps into {out}; the env's terms: {list(env.reward_terms)}")
    return out


if __name__ == "__main__":
    main()
