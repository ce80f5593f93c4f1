"""Run one episode with one Policy per agent and record what happened."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pursuit_env.outcome import Outcome, is_success, pursuer_contacts
from pursuit_env.physics import CONTACT_KINDS


@dataclass
class Episode:
    """One episode's result; field names are ``trials.csv``'s columns.

    ``trajectory`` holds per-step arrays: ``time`` (T+1,) [s], ``positions``
    (T+1, N, 2) [m], ``velocities`` (T+1, N, 2) [m/s], ``accelerations`` (T+1, N, 2)
    [m/s^2], one (T+1,) array per metric [m], ``encircled`` (T+1,) (0 / 1), ``contacts``
    (T+1, K): the contacts begun so far by pair kind (``CONTACT_INFO_KEYS``' order), and
    ``mover_offsets`` (T+1, M, 2) [m]: each moving obstacle's translation,
    ``contact_pairs`` (C, 4): every contact begun (``env.contact_log``: step, kind, the two
    robots, -1 for an obstacle); plus ``evader_capture_time`` (m,) [s] (``inf``: never
    captured).
    """

    outcome: str
    success: bool
    capture_time: float
    """t_c [s]; NaN if not captured."""
    encirclement_time: float
    """t_e [s]: first time d_e <= 0; NaN if never."""
    min_obstacle_distance: float
    """min over the episode of D_o [m]."""
    min_pursuer_distance: float
    """min over the episode of D_p [m]."""
    collisions: int
    """Pursuer contacts with obstacles, pursuers or the evader over the episode."""
    steps: int
    wall_time: float
    """Seconds of wall-clock time the episode took."""
    trajectory: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    traces: dict[str, list[dict[str, Any]]] = field(default_factory=dict, repr=False)
    """Per-agent controller traces (cells, targets, E, phase) where a policy keeps one."""
    n_evaders: int = 1
    """Evaders m of the env."""
    evaders_captured: int = 0
    """Evaders captured by the end of the episode."""
    captured_fraction: float = 0.0
    """``evaders_captured / n_evaders``."""


_METRICS = (
    "capture_distance",
    "encirclement_distance",
    "min_obstacle_distance",
    "min_pursuer_distance",
)

CONTACT_INFO_KEYS = tuple(f"contacts_{kind}" for kind in CONTACT_KINDS)
"""The info keys of the contact counts by pair kind, in the trajectory's ``contacts`` order."""


def rollout(env: Any, policies: dict[str, Any], seed: int | None = None) -> Episode:
    """Run one episode of ``env`` (a pursuit_env ParallelEnv) from ``seed``.

    ``policies`` maps every agent the env exposes to a Policy; each is reset with a
    seed derived from ``seed`` and acts on its own ``env.view(agent)``. Success means
    captured (with several evaders: every one), within the space limit and max_time,
    with no pursuer contact; ``capture_time`` is then the last capture's t_c.

    The trajectory's ``positions`` (and velocities, accelerations) hold every robot of
    the env at every step, pursuers then evaders; an evader out of play keeps the
    position it left at (velocity and acceleration zero).
    """
    missing = sorted(set(env.possible_agents) - set(policies))
    extra = sorted(set(policies) - set(env.possible_agents))
    if missing or extra:
        raise ValueError(
            f"policies must cover the agents exactly: missing {missing}, extra {extra}"
        )
    t0 = time.perf_counter()
    _, infos = env.reset(seed=seed)
    for k, a in enumerate(env.possible_agents):
        policies[a].reset(seed=None if seed is None else seed * 1009 + k)
    first = env.agents[0]
    info = infos[first]
    p0, v0, a0 = env.robot_state()  # the true state (views may be limited)
    times, pos, vel, acc = [0.0], [p0], [v0], [a0]
    series = {m: [info[m]] for m in _METRICS}
    encircled = [info["encircled"]]
    contacts = [[info[k] for k in CONTACT_INFO_KEYS]]
    movers = env.params.scenario.moving_obstacles
    offsets = [[mo.offset(0.0) for mo in movers]]
    steps = 0
    while env.agents:
        actions = {a: policies[a].act(env.view(a)) for a in env.agents}
        _, _, _, _, infos = env.step(actions)
        info = infos[first]
        steps += 1
        times.append(info["time"])
        p1, v1, a1 = env.robot_state()
        pos.append(p1)
        vel.append(v1)
        acc.append(a1)
        for m in _METRICS:
            series[m].append(info[m])
        encircled.append(info["encircled"])
        contacts.append([info[k] for k in CONTACT_INFO_KEYS])
        if movers:
            offsets.append([mo.offset(info["time"]) for mo in movers])
    n_touch = pursuer_contacts(info)
    outcome = Outcome(info["outcome"]).label
    t_e = info["encirclement_time"]
    traj = {
        "time": np.array(times),
        "positions": np.array(pos),
        "velocities": np.array(vel),
        "accelerations": np.array(acc),
    }
    traj.update({m: np.array(s) for m, s in series.items()})
    traj["encircled"] = np.array(encircled, dtype=np.int8)
    traj["contacts"] = np.array(contacts, dtype=np.int64).reshape(-1, len(CONTACT_INFO_KEYS))
    traj["contact_pairs"] = env.contact_log()
    if not movers:
        offsets = [[] for _ in times]
    traj["mover_offsets"] = np.array(offsets, dtype=float).reshape(len(times), len(movers), 2)
    traj["evader_capture_time"] = np.array(info["evader_capture_time"], dtype=float).reshape(-1)
    traces = {a: list(p.trace) for a, p in policies.items() if getattr(p, "trace", None)}
    return Episode(
        outcome=outcome,
        success=is_success(info),
        capture_time=info["time"] if outcome == "captured" else math.nan,
        encirclement_time=float(t_e) if math.isfinite(t_e) else math.nan,
        min_obstacle_distance=float(np.min(traj["min_obstacle_distance"])),
        min_pursuer_distance=float(np.min(traj["min_pursuer_distance"])),
        collisions=n_touch,
        steps=steps,
        wall_time=time.perf_counter() - t0,
        trajectory=traj,
        traces=traces,
        n_evaders=int(env.params.n_evaders),
        evaders_captured=int(info["evaders_captured"]),
        captured_fraction=float(info["captured_fraction"]),
    )
