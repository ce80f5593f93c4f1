"""Environment configuration: a frozen dataclass of keyword arguments, and validation.

Every keyword of ``pursuit_env.parallel_env`` is a field here. Fields left at None take
the scenario's suggestion (``Scenario.defaults``) and then the paper's default (Section
VI: r_i = r_e = 0.3 m, r_c = 1.0 m, v_p,max = 0.3 m/s, v_e,max = 0.2 m/s, dt = 0.24 s).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pursuit_env.scenarios import Box, Scenario, check_box, load_scenario
from pursuit_env.spawn import check_team_fits, check_team_size

DYNAMICS = ("single", "double", "triple")
"""Dynamics: velocity, acceleration or jerk command (the action's meaning)."""
INITS = ("any", "encircled", "not_encircled")
"""Initial-configuration modes (encircled: p_e inside the pursuers' hull, Def. 1)."""

PAPER_DEFAULTS: dict[str, Any] = {
    "n_pursuers": 4,
    "dynamics": "single",
    "evader_dynamics": None,  # same as dynamics
    "pursuer_radius": 0.3,
    "evader_radius": 0.3,
    "capture_radius": 1.0,
    "pursuer_speed": 0.3,
    "evader_speed": 0.2,
    "pursuer_accel": 2.0,
    "evader_accel": 2.0,
    "pursuer_jerk": 5.0,
    "evader_jerk": 5.0,
    "dt": 0.24,
    "max_time": 300.0,
}

_SCENARIO_KEYS = set(PAPER_DEFAULTS)

SCENARIO_DEFAULT = "scenario"
"""``space_limit`` sentinel: use the scenario's own limit."""


@dataclass(frozen=True)
class EnvConfig:
    """Keyword arguments of the pursuit-evasion environment (units: m, m/s, s)."""

    scenario: Any = "open"
    """Built-in name (open, dense, two_obstacles, corridor, dynamic, arena), a path to
    a .toml/.json scenario file, or a Scenario object."""
    n_pursuers: int | None = None
    """Number of pursuers n (>= 1); default the scenario's, else 4."""
    dynamics: str | None = None
    """Pursuers' dynamics: "single" (velocity), "double" (accel.), "triple" (jerk)."""
    evader_dynamics: str | None = None
    """Evader's dynamics; default the same as ``dynamics``."""
    pursuer_radius: float | Sequence[float] | None = None
    """Body and safety radius r_i [m], one value or one per pursuer (default 0.3)."""
    evader_radius: float | None = None
    """Body radius r_e [m] (default 0.3)."""
    capture_radius: float | None = None
    """Capture when the distance between bodies d_c <= r_c [m] (default 1.0)."""
    pursuer_speed: float | Sequence[float] | None = None
    """Speed limit v_p,max [m/s], one value or one per pursuer (default 0.3)."""
    evader_speed: float | None = None
    """Speed limit v_e,max [m/s] (default 0.2)."""
    pursuer_accel: float | Sequence[float] | None = None
    """Acceleration limit [m/s^2] for double/triple dynamics (default 2.0)."""
    evader_accel: float | None = None
    """Evader acceleration limit [m/s^2] (default 2.0)."""
    pursuer_jerk: float | Sequence[float] | None = None
    """Jerk limit [m/s^3] for triple dynamics (default 5.0)."""
    evader_jerk: float | None = None
    """Evader jerk limit [m/s^3] (default 5.0)."""
    dt: float | None = None
    """Replanning step [s]: one env step (default 0.24; 0.1 in ``dynamic``)."""
    max_time: float | None = None
    """Episode time limit [s]; reaching it truncates with outcome "timeout"."""
    max_cycles: int | None = None
    """Optional step limit (PettingZoo's max_cycles); reaching it truncates."""
    init: str = "any"
    """Initial configuration: "any", "encircled" or "not_encircled"."""
    space_limit: Any = SCENARIO_DEFAULT
    """Box (x_min, y_min, x_max, y_max) [m] the evader escapes by leaving, None for no
    limit, or "scenario" for the scenario's (default: spawn box grown by its size)."""
    evader_policy: Any = None
    """None: the evader is an agent. A registered policy name or a Policy object: the
    env drives the evader and only pursuers are agents."""
    evader_policy_kwargs: dict[str, Any] | None = None
    """Keyword arguments for a named ``evader_policy``."""
    render_mode: str | None = None
    """None, "rgb_array" or "human"."""
    physics_substeps: int = 4
    """pymunk sub-steps per env step (fixed, for determinism)."""
    sensing_range: float = 5.0
    """Obstacles nearer than this [m] appear in the observation vector."""
    n_obstacle_obs: int = 4
    """Nearest obstacle parts in the observation vector (zero-padded)."""
    spawn_clearance: float = 0.2
    """Extra clearance [m] between bodies and obstacles in initial configurations."""
    end_on_contact: bool = False
    """Terminate the episode (outcome ``"collided"``) as soon as a pursuer's body begins
    a contact: for learning collision-free pursuit (a success needs zero contacts)."""
    reward_progress: float = 1.0
    """Pursuers' reward per metre that d_c decreases in a step (evader: negative)."""
    reward_own_progress: float = 0.0
    """Each pursuer's own reward per metre that ITS distance to the evader decreases in a
    step (individual shaping for learning; 0 keeps the team reward purely shared)."""
    reward_clearance: float = 0.0
    """Each pursuer's penalty per step, scaled from 0 (its body ``clearance_margin`` or
    more from every obstacle and every other pursuer's body) to 1 (touching): warns
    before a contact (learning)."""
    clearance_margin: float = 0.5
    """The distance [m] below which ``reward_clearance`` starts to apply."""
    reward_encirclement: float = 0.0
    """Pursuers' shared reward per metre that max(d_e, 0) decreases in a step: pays for
    closing the hull round the evader, nothing once it is encircled (learning; a
    potential-based term, so it leaves the optimal policy alone for gamma -> 1)."""
    reward_capture: float = 10.0
    """Pursuers' bonus on capture (evader: the negative)."""
    reward_escape: float = 10.0
    """Pursuers' penalty when the evader escapes (evader: the bonus)."""
    reward_collision: float = 1.0
    """Penalty for each new contact a robot's body makes."""

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> EnvConfig:
        """Build from keyword arguments; an unknown keyword raises TypeError naming it."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(kwargs) - names)
        if unknown:
            raise TypeError(
                f"unknown keyword argument(s) {unknown}; valid keywords: {sorted(names)}"
            )
        return cls(**kwargs)


@dataclass(frozen=True)
class Params:
    """A configuration resolved against its scenario: concrete values, per-agent arrays.

    Index ``n`` (the last) of every per-agent array is the evader.
    """

    config: EnvConfig
    scenario: Scenario
    n_pursuers: int
    dynamics: tuple[str, ...]
    """Dynamics per agent."""
    radius: np.ndarray
    """Body radii per agent [m]."""
    speed: np.ndarray
    """Speed limits per agent [m/s]."""
    accel: np.ndarray
    """Acceleration limits per agent [m/s^2]."""
    jerk: np.ndarray
    """Jerk limits per agent [m/s^3]."""
    capture_radius: float
    dt: float
    max_time: float
    space_limit: Box | None
    pursuer_spawn: Box
    evader_spawn: Box

    @property
    def n_agents(self) -> int:
        """Pursuers plus the evader."""
        return self.n_pursuers + 1


def _positive(name: str, value: Any, allow_zero: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be finite and {bound}, got {value!r}")
    return v


def _per_pursuer(name: str, value: Any, n: int, allow_zero: bool = False) -> np.ndarray:
    if isinstance(value, (str, bytes)):
        raise ValueError(f"{name} must be a number or {n} numbers, got {value!r}")
    if np.ndim(value) == 0:
        return np.full(n, _positive(name, value, allow_zero))
    vals = list(value)
    if len(vals) != n:
        raise ValueError(f"{name} needs one value or n_pursuers={n} values, got {len(vals)}")
    return np.array([_positive(f"{name}[{k}]", v, allow_zero) for k, v in enumerate(vals)])


def resolve(config: EnvConfig) -> Params:
    """Validate ``config`` against its scenario; raise ValueError naming the field."""
    scenario = load_scenario(config.scenario)
    bad = sorted(set(scenario.defaults) - _SCENARIO_KEYS)
    if bad:
        raise ValueError(
            f"scenario {scenario.name}: unknown key(s) {bad} in defaults; "
            f"valid: {sorted(_SCENARIO_KEYS)}"
        )

    def pick(key: str) -> Any:
        v = getattr(config, key)
        if v is not None:
            return v
        if key in scenario.defaults:
            return scenario.defaults[key]
        return PAPER_DEFAULTS[key]

    n = pick("n_pursuers")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n_pursuers must be an integer >= 1, got {n!r}")
    n = int(n)
    check_team_size(n, scenario.pursuer_spawn or scenario.spawn_box, scenario.name)
    dyn = pick("dynamics")
    if dyn not in DYNAMICS:
        raise ValueError(f"dynamics must be one of {DYNAMICS}, got {dyn!r}")
    edyn = pick("evader_dynamics") or dyn
    if edyn not in DYNAMICS:
        raise ValueError(f"evader_dynamics must be one of {DYNAMICS}, got {edyn!r}")
    if config.init not in INITS:
        raise ValueError(f"init must be one of {INITS}, got {config.init!r}")
    if config.init != "any" and n < 3:
        raise ValueError(
            f"init={config.init!r} needs n_pursuers >= 3 (a hull with an interior), got {n}"
        )
    if config.render_mode not in (None, "rgb_array", "human"):
        raise ValueError(
            f"render_mode must be None, 'rgb_array' or 'human', got {config.render_mode!r}"
        )
    radius = np.append(
        _per_pursuer("pursuer_radius", pick("pursuer_radius"), n, allow_zero=True),
        _positive("evader_radius", pick("evader_radius"), allow_zero=True),
    )
    speed = np.append(
        _per_pursuer("pursuer_speed", pick("pursuer_speed"), n),
        _positive("evader_speed", pick("evader_speed")),
    )
    accel = np.append(
        _per_pursuer("pursuer_accel", pick("pursuer_accel"), n),
        _positive("evader_accel", pick("evader_accel")),
    )
    jerk = np.append(
        _per_pursuer("pursuer_jerk", pick("pursuer_jerk"), n),
        _positive("evader_jerk", pick("evader_jerk")),
    )
    rc = _positive("capture_radius", pick("capture_radius"), allow_zero=True)
    dt = _positive("dt", pick("dt"))
    max_time = _positive("max_time", pick("max_time"))
    if config.max_cycles is not None and (
        isinstance(config.max_cycles, bool)
        or not isinstance(config.max_cycles, (int, np.integer))
        or config.max_cycles < 1
    ):
        raise ValueError(f"max_cycles must be None or an integer >= 1, got {config.max_cycles!r}")
    sub = config.physics_substeps
    if isinstance(sub, bool) or not isinstance(sub, (int, np.integer)) or sub < 1:
        raise ValueError(f"physics_substeps must be an integer >= 1, got {sub!r}")
    _positive("sensing_range", config.sensing_range)
    k = config.n_obstacle_obs
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 0:
        raise ValueError(f"n_obstacle_obs must be an integer >= 0, got {k!r}")
    _positive("spawn_clearance", config.spawn_clearance, allow_zero=True)
    _positive("clearance_margin", config.clearance_margin)
    if not isinstance(config.end_on_contact, (bool, np.bool_)):
        raise ValueError(f"end_on_contact must be True or False, got {config.end_on_contact!r}")
    for key in (
        "reward_progress",
        "reward_own_progress",
        "reward_clearance",
        "reward_encirclement",
        "reward_capture",
        "reward_escape",
        "reward_collision",
    ):
        v = getattr(config, key)
        if not (isinstance(v, (int, float)) and math.isfinite(v)):
            raise ValueError(f"{key} must be a finite number, got {v!r}")

    if isinstance(config.space_limit, str) and config.space_limit == SCENARIO_DEFAULT:
        limit = scenario.resolved_space_limit()
    elif config.space_limit is None:
        limit = None
    else:
        limit = check_box(config.space_limit, "space_limit")

    if speed[n] >= speed[:n].min():
        warnings.warn(
            f"evader_speed={speed[n]} m/s >= pursuer_speed={speed[:n].min()} m/s: "
            "Theorem 1's encirclement and capture guarantee assumes v_e,max < v_p,max",
            stacklevel=3,
        )
    check_team_fits(
        n, radius[:n], config.spawn_clearance, scenario.pursuer_spawn or scenario.spawn_box,
        scenario.name,
    )  # fmt: skip
    return Params(
        config=config,
        scenario=scenario,
        n_pursuers=n,
        dynamics=(dyn,) * n + (edyn,),
        radius=radius,
        speed=speed,
        accel=accel,
        jerk=jerk,
        capture_radius=rc,
        dt=dt,
        max_time=max_time,
        space_limit=limit,
        pursuer_spawn=scenario.pursuer_spawn or scenario.spawn_box,
        evader_spawn=scenario.evader_spawn or scenario.spawn_box,
    )
