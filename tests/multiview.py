"""Helpers for the several-evader controller tests: hand-built views, action digests."""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np

import pursuit_env
from pursuit_env.view import read_only


def multi_views(n, m, scenario="open", positions=None, seed=0, velocities=None, **kw):
    """The n pursuers' views of a world of n pursuers and m evaders (contract row order).

    Built from a one-evader env of n + m - 1 pursuers (its spawn, obstacles and limits):
    the last m rows are renamed ``evader_0 .. evader_{m-1}`` and given the evader's
    radius and speed limit. ``positions`` ``(n + m, 2)`` [m] places the robots.
    """
    env = pursuit_env.parallel_env(scenario=scenario, n_pursuers=n + m - 1, **kw)
    opts = None if positions is None else {"positions": np.asarray(positions, float)}
    env.reset(seed=seed, options=opts)
    base = env.view("pursuer_0")
    names = tuple(f"pursuer_{i}" for i in range(n)) + tuple(f"evader_{k}" for k in range(m))
    radii = read_only(np.r_[base.radii[:n], [float(base.radii[-1])] * m])
    speeds = read_only(np.r_[base.speed_limits[:n], [float(base.speed_limits[-1])] * m])
    vel = base.velocities if velocities is None else read_only(velocities)
    return [
        dataclasses.replace(
            base,
            agent=names[i],
            index=i,
            agent_names=names,
            radii=radii,
            speed_limits=speeds,
            velocities=vel,
        )
        for i in range(n)
    ]


def drop(view, names):
    """``view`` without the robots ``names`` (as when a captured evader leaves it)."""
    keep = [j for j, a in enumerate(view.agent_names) if a not in set(names)]
    idx = np.asarray(keep)
    rows = {
        f: read_only(getattr(view, f)[idx])
        for f in ("positions", "velocities", "accelerations", "radii", "speed_limits",
                  "accel_limits", "jerk_limits")
    }  # fmt: skip
    return dataclasses.replace(
        view,
        agent_names=tuple(view.agent_names[j] for j in keep),
        index=keep.index(view.index),
        **rows,
    )


ONE_EVADER_CASES = (
    ("becbvc", "open", 4, "single", {}),
    ("becbvc", "dense", 4, "single", {}),
    ("becbvc", "corridor", 3, "single", {}),
    ("becbvc", "dynamic", 4, "single", {}),
    ("becbvc", "dense", 6, "single", {"intercept": 3.0}),
    ("becbvc", "dense", 4, "single", {"density": "grid", "shrink": "paper"}),
    ("becbvc-mpc", "dense", 3, "double", {}),
    ("am", "open", 4, "single", {}),
    ("sh", "open", 4, "single", {}),
    ("oavc", "dense", 4, "single", {}),
    ("shield", "dense", 4, "single", {}),
)
"""(controller, scenario, n, dynamics, params) of the one-evader action digest."""


def one_evader_digest(factories, steps=30, seeds=(0, 1)):
    """SHA-256 of every pursuer action of seeded one-evader episodes, and their count.

    ``factories`` maps a controller name of ``ONE_EVADER_CASES`` to ``f(params) -> Policy``;
    the evader is MCP. The actions drive the env, so a changed action changes the rest.
    """
    from agents import make_policy

    h = hashlib.sha256()
    count = 0
    for name, scenario, n, dynamics, params in ONE_EVADER_CASES:
        for seed in seeds:
            env = pursuit_env.parallel_env(scenario=scenario, n_pursuers=n, dynamics=dynamics)
            env.reset(seed=seed)
            pols = {a: factories[name](params) for a in env.possible_agents[:-1]}
            evader = make_policy("mcp")
            for _ in range(steps if dynamics == "single" else steps // 3):
                if not env.agents:
                    break
                acts = {}
                for a in env.agents:
                    v = env.view(a)
                    if a.startswith("evader"):
                        acts[a] = evader.act(v)
                        continue
                    acts[a] = np.asarray(pols[a].act(v), dtype=np.float32)
                    h.update(acts[a].tobytes())
                    count += 1
                env.step(acts)
    return h.hexdigest(), count
