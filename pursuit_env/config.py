"""Environment configuration: a frozen dataclass of keyword arguments, and validation.

Every keyword of ``pursuit_env.parallel_env`` is a field here. Fields left at None take
the scenario's suggestion (``Scenario.defaults``) and then the paper's default (Section
VI: r_i = r_e = 0.3 m, r_c = 1.0 m, v_p,max = 0.3 m/s, v_e,max = 0.2 m/s, dt = 0.24 s).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pursuit_env.checks import check_int
from pursuit_env.physics import MAX_SUBSTEPS, substeps_needed
from pursuit_env.rules.outcome import check_terminations
from pursuit_env.rules.rewards import check_terms
from pursuit_env.scenarios import Box, Scenario, check_box, load_scenario
from pursuit_env.scenarios.base import MAX_LENGTH, MAX_SPEED, is_real, real
from pursuit_env.spawn import (
    MAX_PURSUERS,
    check_crowding,
    check_team_fits,
    check_team_size,
    mover_track,
    packing_bound,
)

DYNAMICS = ("single", "double", "triple")
"""Dynamics: velocity, acceleration or jerk command (the action's meaning)."""
INITS = ("any", "encircled", "not_encircled", "escapable")
"""Initial-configuration modes (encircled: p_e inside the pursuers' hull, Def. 1)."""

PAPER_DEFAULTS: dict[str, Any] = {
    "n_pursuers": 4,
    "n_evaders": 1,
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
    n_evaders: int | None = None
    """Number of evaders m (>= 1; agents ``evader_0 .. evader_{m-1}``); default the
    scenario's, else 1. Each is captured, or escapes, on its own (docs/multi_evader.md)."""
    dynamics: str | None = None
    """Pursuers' dynamics: "single" (velocity), "double" (accel.), "triple" (jerk)."""
    evader_dynamics: str | None = None
    """Evader's dynamics; default the same as ``dynamics``."""
    pursuer_radius: float | Sequence[float] | None = None
    """Body and safety radius r_i [m], one value or one per pursuer (default 0.3)."""
    evader_radius: float | None = None
    """Body radius r_e [m] of every evader (default 0.3)."""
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
    """Initial configuration: "any", "encircled" or "not_encircled" (every evader inside or
    outside the pursuers' hull), or "escapable" (some evader can leave the space limit by a
    straight run no pursuer can intercept, ``metrics.escapable``: a curriculum for learned
    evaders)."""
    space_limit: Any = SCENARIO_DEFAULT
    """Box (x_min, y_min, x_max, y_max) [m] the evader escapes by leaving, None for no
    limit, or "scenario" for the scenario's (default: spawn box grown by its size)."""
    evader_policy: Any = None
    """None: the evaders are agents. A registered policy name or a Policy object: the
    env drives every evader (one policy instance per evader: a name is made once per
    evader, an object drives ``evader_0`` and deep copies of it the others) and only
    pursuers are agents."""
    evader_policy_kwargs: dict[str, Any] | None = None
    """Keyword arguments for a named ``evader_policy``."""
    pursuer_policy: Any = None
    """None: the pursuers are agents. A registered policy name (``"becbvc"``, ``"sh"``,
    ``"mappo"``, ``"mappo-shield"``, ...: one new policy per world and pursuer; a learned
    one loads its default checkpoint), a Policy object (it drives ``pursuer_0``, deep
    copies of it the others) or a list of ``n_pursuers`` Policy objects (one per pursuer,
    in pursuer order): the env drives every pursuer and only the evaders are agents.
    Not with ``evader_policy`` (one role must learn)."""
    pursuer_policy_kwargs: dict[str, Any] | None = None
    """Keyword arguments for a named ``pursuer_policy`` (e.g. ``{"checkpoint": PATH}``)."""
    render_mode: str | None = None
    """None, "rgb_array" or "human"."""
    physics_substeps: int = 4
    """Fewest pymunk sub-steps per env step; the env takes more (a fixed count for the
    configuration, so still deterministic) where a fast body could otherwise pass
    through a thin obstacle or another body (see docs/robustness.md)."""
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
    reward_exit: float = 0.0
    """Pursuers' shared reward per metre that the evader's distance to the space limit's
    edge grows in a step (evader: per metre it closes on the edge, shaping for a learned
    evader; 0 without a space limit)."""
    reward_collision: float = 1.0
    """Penalty for each new contact a robot's body makes."""
    reward_terms: tuple[Any, ...] | None = None
    """The reward terms in force (None: the built-in terms with a non-zero
    ``reward_*`` weight). Each item is a built-in term's name ("progress", ...: it takes
    its ``reward_<name>`` weight), "defaults" (those terms) or a
    ``pursuit_env.rules.RewardTerm`` object; the scenario's own terms are added
    (docs/architecture.md)."""
    # --- limited sensing and communication (pursuit_env.sensing, docs/sensing.md) ---
    limited_views: bool = False
    """True: a pursuer's AgentView holds only the robots (centre distance minus their
    radius) and obstacle parts within ``sensing_range``, what its teammates relay, and
    the evader's last known position. False: full knowledge (the paper's setting)."""
    comm_range: float = 0.0
    """Pursuers within this centre distance [m] relay what they sense (0: none); needs
    ``limited_views``."""
    comm_hops: int = 1
    """How many hops a relayed reading travels through pursuers within ``comm_range``."""
    position_noise: float = 0.0
    """Std [m] of the Gaussian noise on each position a pursuer measures of another
    robot (per axis, fresh each step, seeded by the env's seed); 0: exact."""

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

    Every per-agent array holds the pursuers ``0 .. n-1``, then the evaders
    ``n .. n+m-1``; with one evader, index ``n`` (the last) is it.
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
    substeps: int = 4
    """pymunk sub-steps per env step: ``physics_substeps``, raised where a body could
    pass through an obstacle or another body (``physics.substeps_needed``)."""
    n_evaders: int = 1
    """Number of evaders m."""

    @property
    def n_agents(self) -> int:
        """Pursuers plus evaders: n + m."""
        return self.n_pursuers + self.n_evaders


MAX_ACCEL = 1e6
"""Largest acceleration limit accepted [m/s^2]."""
MAX_JERK = 1e8
"""Largest jerk limit accepted [m/s^3]."""
MAX_DT = 1e4
"""Longest env step accepted [s]."""
MAX_TIME = 1e9
"""Longest episode accepted [s]."""
MAX_WEIGHT = 1e6
"""Largest reward weight accepted (in absolute value)."""
MAX_COUNT = 1000
MAX_CYCLES = 2**53
"""Largest step limit ``max_cycles`` accepted (every such int is exact as a float64)."""
"""Most pursuers, evaders, and obstacle slots in an observation, accepted."""
REWARD_KEYS = (
    "reward_progress",
    "reward_own_progress",
    "reward_clearance",
    "reward_encirclement",
    "reward_capture",
    "reward_escape",
    "reward_exit",
    "reward_collision",
)
"""The reward weights (finite, at most ``MAX_WEIGHT`` in absolute value)."""


def _positive(name: str, value: Any, allow_zero: bool = False, limit: float = MAX_LENGTH) -> float:
    if not is_real(value):
        raise ValueError(f"{name} must be a number, got {value!r} ({type(value).__name__})")
    try:
        v = float(value)
    except OverflowError:
        v = math.inf
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be finite and {bound}, got {value!r}")
    if v > limit:
        raise ValueError(f"{name} must be <= {limit:g}, got {value!r}")
    return v


def _integer(name: str, value: Any, lo: int, hi: int | None = None) -> int:
    return check_int(value, name, lo, hi)


def _per_pursuer(
    name: str, value: Any, n: int, allow_zero: bool = False, limit: float = MAX_LENGTH
) -> np.ndarray:
    if isinstance(value, (str, bytes, Mapping)):
        raise ValueError(f"{name} must be a number or {n} numbers, got {value!r}")
    if np.ndim(value) == 0:
        return np.full(n, _positive(name, value, allow_zero, limit))
    try:
        vals = list(value)
    except TypeError:
        raise ValueError(f"{name} must be a number or {n} numbers, got {value!r}") from None
    if len(vals) != n:
        raise ValueError(f"{name} needs one value or n_pursuers={n} values, got {len(vals)}")
    return np.array([_positive(f"{name}[{k}]", v, allow_zero, limit) for k, v in enumerate(vals)])


def _choice(name: str, value: Any, options: tuple[Any, ...]) -> Any:
    if not any(value is o or (isinstance(value, str) and value == o) for o in options):
        raise ValueError(f"{name} must be one of {options}, got {value!r}")
    return value


def _contains(outer: Box, inner: Box) -> bool:
    return (
        outer[0] <= inner[0]
        and outer[1] <= inner[1]
        and inner[2] <= outer[2]
        and inner[3] <= outer[3]
    )


class _Picker:
    """The value in force for each keyword: the config's, the scenario file's, the paper's."""

    def __init__(self, config: EnvConfig, scenario: Scenario) -> None:
        self.config, self.scenario, self.where = config, scenario, scenario.label
        bad = sorted(str(k) for k in set(scenario.defaults) - _SCENARIO_KEYS)
        if bad:
            raise ValueError(
                f"{self.where}: unknown key(s) {bad} in defaults; valid: {sorted(_SCENARIO_KEYS)}"
            )

    def __call__(self, key: str) -> tuple[Any, str]:
        """The value in force for ``key`` and how an error message names it."""
        v = getattr(self.config, key)
        if v is not None:
            return v, key
        if key in self.scenario.defaults:
            return self.scenario.defaults[key], f"{self.where}: defaults.{key}"
        return PAPER_DEFAULTS[key], key

    def per_robot(
        self,
        key: str,
        ekey: str,
        n: int,
        allow_zero: bool = False,
        limit: float = MAX_LENGTH,
        m: int = 1,
    ) -> np.ndarray:
        """``(n + m,)``: the pursuers' ``key`` (one value or one each), the evaders' ``ekey``."""
        v, name = self(key)
        ev, ename = self(ekey)
        return np.append(
            _per_pursuer(name, v, n, allow_zero, limit),
            [_positive(ename, ev, allow_zero, limit)] * m,
        )


def _check_options(config: EnvConfig) -> int:
    """Check the keywords no scenario sets; returns ``physics_substeps``."""
    if config.max_cycles is not None:
        _integer("max_cycles", config.max_cycles, 1, MAX_CYCLES)
    sub = _integer("physics_substeps", config.physics_substeps, 1, MAX_SUBSTEPS)
    _positive("sensing_range", config.sensing_range)
    _integer("n_obstacle_obs", config.n_obstacle_obs, 0, MAX_COUNT)
    _positive("spawn_clearance", config.spawn_clearance, allow_zero=True)
    _check_sensing(config)  # limited sensing (pursuit_env.sensing)
    _positive("clearance_margin", config.clearance_margin)
    if not isinstance(config.end_on_contact, (bool, np.bool_)):
        raise ValueError(f"end_on_contact must be True or False, got {config.end_on_contact!r}")
    for key in REWARD_KEYS:
        real(getattr(config, key), key, MAX_WEIGHT)
    for role in ("evader", "pursuer"):
        kw = getattr(config, f"{role}_policy_kwargs")
        if kw is not None and not (isinstance(kw, Mapping) and all(isinstance(k, str) for k in kw)):
            raise ValueError(
                f"{role}_policy_kwargs must be None or a dict of keyword arguments, got {kw!r}"
            )
    return sub


def is_policy(obj: Any) -> bool:
    """Whether ``obj`` can drive a robot: it has ``reset(seed=None)`` and ``act(view)``."""
    return callable(getattr(obj, "act", None)) and callable(getattr(obj, "reset", None))


def check_pursuer_policy(config: EnvConfig, n: int) -> None:
    """Raise naming ``pursuer_policy`` when it cannot drive the ``n`` pursuers.

    Refused: set together with ``evader_policy`` (ValueError: both roles scripted leaves
    no agent), a name that is not a non-empty str, a list of other than ``n`` policies
    (ValueError), an object or list item without ``reset`` and ``act`` (TypeError), and
    ``pursuer_policy_kwargs`` without a named ``pursuer_policy`` (ValueError).
    """
    pol = config.pursuer_policy
    if pol is None:
        if config.pursuer_policy_kwargs:
            raise ValueError(
                f"pursuer_policy_kwargs={config.pursuer_policy_kwargs!r} needs a named "
                "pursuer_policy (it is None: the pursuers are agents)"
            )
        return
    if config.evader_policy is not None:
        raise ValueError(
            f"pursuer_policy={_short(pol)} and evader_policy={_short(config.evader_policy)} "
            "are both set: with both roles scripted no robot is an agent; set one of them "
            "to None"
        )
    if isinstance(pol, str):
        if not pol:
            raise ValueError("pursuer_policy must be a registered policy name, got ''")
        return
    if config.pursuer_policy_kwargs:
        raise ValueError(
            f"pursuer_policy_kwargs={config.pursuer_policy_kwargs!r} applies to a named "
            f"pursuer_policy only, got the object {_short(pol)}"
        )
    if isinstance(pol, (list, tuple)):
        if len(pol) != n:
            raise ValueError(
                f"pursuer_policy is a list of {len(pol)} policies; n_pursuers={n} needs "
                f"exactly {n} (one per pursuer, in pursuer order)"
            )
        for i, item in enumerate(pol):
            if not is_policy(item):
                raise TypeError(
                    f"pursuer_policy[{i}] must be a Policy with reset(seed=None) and "
                    f"act(view), got {_short(item)} ({type(item).__name__})"
                )
        return
    if not is_policy(pol):
        raise TypeError(
            "pursuer_policy must be None, a registered policy name, a Policy with "
            f"reset(seed=None) and act(view), or a list of {n} of them; got {_short(pol)} "
            f"({type(pol).__name__})"
        )


def _short(obj: Any, limit: int = 80) -> str:
    """``repr(obj)``, cut to ``limit`` characters."""
    r = repr(obj)
    return r if len(r) <= limit else r[: limit - 3] + "..."


def _check_sensing(config: EnvConfig) -> None:
    """Check the limited-sensing keywords (``pursuit_env.sensing``)."""
    if not isinstance(config.limited_views, (bool, np.bool_)):
        raise ValueError(f"limited_views must be True or False, got {config.limited_views!r}")
    comm = _positive("comm_range", config.comm_range, allow_zero=True)
    _integer("comm_hops", config.comm_hops, 0, MAX_COUNT)
    _positive("position_noise", config.position_noise, allow_zero=True)
    if comm > 0 and not config.limited_views:
        raise ValueError(
            f"comm_range={config.comm_range!r} needs limited_views=True (with full views "
            "there is nothing to relay)"
        )


def _check_spawn_boxes(scenario: Scenario, radius: np.ndarray, n: int) -> None:
    """Every spawn box of the scenario must hold the body of each robot that may start there.

    ``pursuer_spawn`` the largest pursuer's, ``evader_spawn`` the evader's, and
    ``spawn_box`` the largest robot's, whether or not the teams' own boxes are given (one
    rule for every box; ``spawn_box`` is also the origin of the observations).
    """
    boxes = [("spawn_box", scenario.spawn_box, float(radius.max()), "every robot's")]
    if scenario.pursuer_spawn is not None:
        boxes.append(
            ("pursuer_spawn", scenario.pursuer_spawn, float(radius[:n].max()), "a pursuer's")
        )
    if scenario.evader_spawn is not None:
        boxes.append(("evader_spawn", scenario.evader_spawn, float(radius[n]), "the evader's"))
    for key, box, r, who in boxes:
        if min(box[2] - box[0], box[3] - box[1]) < 2 * r:
            raise ValueError(
                f"{scenario.label}: {key}={box} is too small for {who} body "
                f"(diameter {2 * r} m); use a larger box or smaller radii"
            )


def _check_evaders_fit(
    m: int, n: int, radius: float, clearance: float, box: Box, scenario: Scenario
) -> None:
    """Raise ValueError naming ``n_evaders`` when m evaders cannot start.

    Too many robots to observe, or more evaders than fit their spawn box ``box`` [m]
    by the packing bound.
    """
    if n + m - 1 > MAX_PURSUERS:
        raise ValueError(
            f"n_pursuers={n} and n_evaders={m}: every robot observes the n + m - 1 others, "
            f"at most {MAX_PURSUERS} of them; use fewer robots"
        )
    bound = packing_bound(box, radius, clearance)
    if m > bound:
        raise ValueError(
            f"n_evaders={m} cannot fit the evader spawn box {tuple(box)} of scenario "
            f"{scenario.name!r}: at most {int(bound)} evaders of radius {radius} m with "
            f"spawn_clearance={clearance} m fit there (packing bound); use fewer evaders"
        )


def _space_limit(
    config: EnvConfig, scenario: Scenario, evader_spawn: Box, evader_radius: float
) -> Box | None:
    """The space limit in force, checked against the evader's spawn box."""
    if isinstance(config.space_limit, str) and config.space_limit == SCENARIO_DEFAULT:
        limit = scenario.resolved_space_limit()
        limit_name = f"{scenario.label}: space_limit"
    elif config.space_limit is None:
        return None
    else:
        limit = check_box(config.space_limit, "space_limit")
        limit_name = "space_limit"
    if limit is None:
        return None
    re = evader_radius
    area = (
        evader_spawn[0] + re,
        evader_spawn[1] + re,
        evader_spawn[2] - re,
        evader_spawn[3] - re,
    )
    if not (area[0] <= area[2] and area[1] <= area[3]):
        area = evader_spawn
    if not (
        limit[0] < area[2] and area[0] < limit[2] and limit[1] < area[3] and area[1] < limit[3]
    ):
        raise ValueError(
            f"{limit_name}={limit} does not overlap the evader's spawn box "
            f"{evader_spawn}: every random start would be outside it and the episode "
            "end at its first step; use a larger space_limit, None for no limit, or "
            "move the spawn box"
        )
    if not _contains(limit, area):
        warnings.warn(
            f"{limit_name}={limit} does not contain the evader's spawn box "
            f"{evader_spawn}: reset() refuses a random start outside it (pass "
            "options['positions'] instead)",
            stacklevel=4,
        )
    return limit


def _plain(config: EnvConfig, substeps: int, n_evaders: int) -> EnvConfig:
    """``config`` with its numbers as plain Python values (np.float32(1.0) acts as 1.0).

    ``n_evaders`` is the resolved count (the scenario's or 1 when the field was None).
    """
    return dataclasses.replace(
        config,
        n_evaders=n_evaders,
        **{key: float(getattr(config, key)) for key in REWARD_KEYS},
        sensing_range=float(config.sensing_range),
        spawn_clearance=float(config.spawn_clearance),
        clearance_margin=float(config.clearance_margin),
        n_obstacle_obs=int(config.n_obstacle_obs),
        physics_substeps=substeps,
        reward_terms=(
            None
            if config.reward_terms is None
            else check_terms(config.reward_terms, "reward_terms", names=True)
        ),
        max_cycles=None if config.max_cycles is None else int(config.max_cycles),
        end_on_contact=bool(config.end_on_contact),
        # limited sensing (pursuit_env.sensing)
        limited_views=bool(config.limited_views),
        comm_range=float(config.comm_range),
        comm_hops=int(config.comm_hops),
        position_noise=float(config.position_noise),
    )


def resolve(config: EnvConfig) -> Params:
    """Validate ``config`` against its scenario; raise ValueError naming the field.

    A value taken from the scenario's ``defaults`` is named as
    ``scenario file '<path>': defaults.<key>``.
    """
    scenario = load_scenario(config.scenario)
    pick = _Picker(config, scenario)
    n = _integer(*reversed(pick("n_pursuers")), 1)  # bounded by spawn.check_team_size
    check_team_size(n, scenario.pursuer_spawn or scenario.spawn_box, scenario.name)
    m = _integer(*reversed(pick("n_evaders")), 1, MAX_COUNT)
    dyn = _choice(*reversed(pick("dynamics")), DYNAMICS)
    edyn_v, edyn_name = pick("evader_dynamics")
    edyn = dyn if edyn_v is None else _choice(edyn_name, edyn_v, DYNAMICS)
    _choice("init", config.init, INITS)
    if config.init in ("encircled", "not_encircled") and n < 3:
        raise ValueError(
            f"init={config.init!r} needs n_pursuers >= 3 (a hull with an interior), got {n}"
        )
    _choice("render_mode", config.render_mode, (None, "rgb_array", "human"))
    radius = pick.per_robot("pursuer_radius", "evader_radius", n, allow_zero=True, m=m)
    speed = pick.per_robot("pursuer_speed", "evader_speed", n, limit=MAX_SPEED, m=m)
    accel = pick.per_robot("pursuer_accel", "evader_accel", n, limit=MAX_ACCEL, m=m)
    jerk = pick.per_robot("pursuer_jerk", "evader_jerk", n, limit=MAX_JERK, m=m)
    rc = _positive(*reversed(pick("capture_radius")), allow_zero=True)
    dt = _positive(*reversed(pick("dt")), limit=MAX_DT)
    max_time = _positive(*reversed(pick("max_time")), limit=MAX_TIME)
    sub = _check_options(config)
    check_pursuer_policy(config, n)
    _check_spawn_boxes(scenario, radius, n)
    pursuer_spawn = scenario.pursuer_spawn or scenario.spawn_box
    evader_spawn = scenario.evader_spawn or scenario.spawn_box
    limit = _space_limit(config, scenario, evader_spawn, float(radius[n]))
    if config.init == "escapable" and limit is None:
        raise ValueError("init='escapable' needs a space_limit (the evader escapes by leaving it)")
    single = np.array([d == "single" for d in (dyn,) * n + (edyn,) * m])
    parts = [*scenario.static_parts(), *(mo.vertices for mo in scenario.moving_obstacles)]
    mover_speed = max((mo.speed for mo in scenario.moving_obstacles), default=0.0)
    substeps = substeps_needed(radius, speed, accel, single, parts, mover_speed, dt, sub)
    if speed[n] >= speed[:n].min():
        warnings.warn(
            f"evader_speed={speed[n]} m/s >= pursuer_speed={speed[:n].min()} m/s: "
            "Theorem 1's encirclement and capture guarantee assumes v_e,max < v_p,max",
            stacklevel=3,
        )
    config = _plain(config, sub, m)
    check_terms(scenario.reward_terms, f"{scenario.label}: reward_terms")
    check_terminations(scenario.terminations, f"{scenario.label}: terminations")
    check_team_fits(n, radius[:n], config.spawn_clearance, pursuer_spawn, scenario.name)
    _check_evaders_fit(m, n, float(radius[n]), config.spawn_clearance, evader_spawn, scenario)
    tracks = [mover_track(mo.vertices, mo.path) for mo in scenario.moving_obstacles]
    check_crowding(n, m, float(radius[:n].min()), float(radius[n]), config.spawn_clearance, rc,
                   pursuer_spawn, evader_spawn, [*scenario.static_parts(), *tracks],
                   scenario.name)  # fmt: skip
    return Params(
        config=config,
        scenario=scenario,
        n_pursuers=n,
        dynamics=(dyn,) * n + (edyn,) * m,
        radius=radius,
        speed=speed,
        accel=accel,
        jerk=jerk,
        capture_radius=rc,
        dt=dt,
        max_time=max_time,
        space_limit=limit,
        pursuer_spawn=pursuer_spawn,
        evader_spawn=evader_spawn,
        substeps=substeps,
        n_evaders=m,
    )
