"""Seeded fuzz of every user input: each case is a clear refusal or a valid twin.

Eight families of inputs: step actions, env keywords, scenario files (TOML and JSON),
policy parameters, ``--resume`` files (corrupted ``trials.csv``), scenario spawn boxes,
seeds and reset options, and batched action dtypes (the last two through
``pursuit_env.checks``, the checks reset and the vector env's step are to call). For every case the oracle first decides, independently of
the code under test, whether the input is well-formed (the right type: real numbers
where numbers go, strings where names go). Then:

* a refusal must be a ValueError / TypeError / RuntimeError whose message names the
  field (the agent, keyword, parameter, or the file and the key path), and a refused
  step must leave the env exactly as its twin that was never given the bad input;
* an accepted input must be well-formed and behave exactly as its twin built from the
  plain Python value (``np.float32(1.0)`` as ``1.0``, ``[5, 5]`` as ``[5.0, 5.0]``);
* a well-formed input that is in range (marked ``must_accept``) must not be refused.

The counts are printed by ``test_fuzz_summary`` (``pytest -rA -s tests/pursuit_env/test_fuzz.py``)
and are in its assertion message. ``PURSUIT_FULL=1`` with ``-m full`` runs ten times
as many cases with other seeds.
"""

from __future__ import annotations

import collections
import contextlib
import copy
import dataclasses
import importlib
import inspect
import json
import math
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import agents
import pursuit_env
from pursuit_env.scenarios import scenario_from_dict

ERRORS = (ValueError, TypeError, RuntimeError)
MISSING = object()
"""Canonical value of an input that is not well-formed: it must be refused."""


def is_real(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(
        v, (bool, np.bool_)
    )


def plain_number(v: Any) -> Any:
    """The plain Python number of a real ``v`` (int stays int), else MISSING."""
    if not is_real(v):
        return MISSING
    if isinstance(v, (int, np.integer)):
        return int(v)
    return float(v)


class Tally:
    """Counts per family and outcome, and the failures with their inputs."""

    def __init__(self) -> None:
        self.counts: collections.Counter[tuple[str, str]] = collections.Counter()
        self.failures: list[str] = []

    def clear(self, family: str) -> None:
        self.counts[family, "clear"] += 1

    def valid(self, family: str) -> None:
        self.counts[family, "valid"] += 1

    def fail(self, family: str, what: str) -> None:
        self.counts[family, "FAILED"] += 1
        self.failures.append(f"[{family}] {what}")

    def total(self, family: str | None = None) -> int:
        return sum(c for (f, _), c in self.counts.items() if family in (None, f))

    def line(self) -> str:
        fams = sorted({f for f, _ in self.counts})
        parts = [
            f"{f}: {self.counts[f, 'clear']} clear / {self.counts[f, 'valid']} valid"
            + (f" / {self.counts[f, 'FAILED']} FAILED" if self.counts[f, "FAILED"] else "")
            for f in fams
        ]
        ok = sum(self.counts[f, k] for f in fams for k in ("clear", "valid"))
        return f"fuzz {self.total()} cases ({ok} clear or valid): " + "; ".join(parts)


def names_field(exc: BaseException, *names: str) -> bool:
    return isinstance(exc, ERRORS) and all(n in str(exc) for n in names)


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # e.g. a faster evader: warned, not refused
        yield


# ---------------------------------------------------------------- values
def number_pool(rng: np.random.Generator, base: float) -> list[tuple[Any, bool]]:
    """(value, must_accept) variants of a valid number ``base``, well-formed or not."""
    exp = float(rng.uniform(5, 308))
    return [
        (base, True),
        (np.float32(base), True),
        (np.float64(base), True),
        (int(base) if float(base).is_integer() else base, True),
        (str(base), False),
        (str(base).encode(), False),
        (True, False),
        (False, False),
        (np.bool_(True), False),
        (math.nan, False),
        (math.inf, False),
        (-math.inf, False),
        (-abs(base) - 1.0, False),
        (10.0**exp, False),
        (-(10.0**exp), False),
        (10**400, False),
        ([base], False),
        ((base,), False),
        ({"value": base}, False),
        (complex(base, 0), False),
        (object(), False),
        (None, False),
    ]


def canonical_number(v: Any) -> Any:
    """Plain float of a well-formed number (int kept for ints), else MISSING."""
    return plain_number(v)


# ---------------------------------------------------------------- actions
def action_pool(rng: np.random.Generator) -> list[Any]:
    x, y = rng.uniform(-2, 2, 2)
    big = 10.0 ** rng.uniform(2, 308)
    return [
        np.array([x, y]),
        np.array([x, y], np.float32),
        np.array([x, y], np.float16),
        [float(x), float(y)],
        (float(x), float(y)),
        [int(round(x)), int(round(y))],
        np.array([1, -1], np.int8),
        [big, -big],
        [-1.7e308, 1.7e308],
        [1.7e308, 1e-300],
        [np.nan, y],
        [x, np.inf],
        [-np.inf, -np.inf],
        [str(x), str(y)],
        "0.5",
        b"\x00\x01",
        None,
        True,
        [True, False],
        [x],
        [x, y, x],
        [[x, y]],
        np.zeros((1, 2)),
        [],
        {"x": x, "y": y},
        [1j, 0.0],
        [10**400, 0],
        np.array([x, y], dtype=object),
        [object(), 1.0],
        float(x),
    ]


def canonical_action(v: Any) -> Any:
    """The float64 (2,) command a well-formed action means, else MISSING."""
    if isinstance(v, (str, bytes, dict)) or v is None:
        return MISSING
    try:
        a = np.asarray(v)
    except (TypeError, ValueError, OverflowError):
        return MISSING
    if a.dtype.kind not in "fiu" or a.shape != (2,):
        return MISSING
    a = a.astype(np.float64)
    if not np.isfinite(a).all():
        return MISSING
    with np.errstate(over="ignore"):
        if not np.isfinite(np.hypot(a[0], a[1])):  # huge: the same direction, scaled
            a = a / np.abs(a).max()
    return a


def _env_snapshot(env: Any) -> tuple:
    return (env.state().tobytes(), env.view(env.possible_agents[0]).time, list(env.agents))


def run_actions(tally: Tally, seed: int, cases: int) -> None:
    """Step a subject env and its twin in lockstep; the subject gets fuzzed actions."""
    rng = np.random.default_rng(seed)
    subject = pursuit_env.parallel_env(scenario="dense", max_time=12.0)
    twin = pursuit_env.parallel_env(scenario="dense", max_time=12.0)
    episode = 0

    def restart() -> None:
        nonlocal episode
        episode += 1
        for e in (subject, twin):
            e.reset(seed=seed * 1000 + episode)

    restart()
    for case in range(cases):
        if not subject.agents:
            restart()
        live = list(subject.agents)
        plain = {a: rng.uniform(-1, 1, 2) for a in live}
        fuzzed = dict(plain)
        kind = rng.integers(10)
        if kind == 0:  # the dict itself is wrong
            choice = int(rng.integers(4))
            if choice == 0:
                fuzzed.pop(live[int(rng.integers(len(live)))])
            elif choice == 1:
                fuzzed["pursuer_99"] = np.zeros(2)
            elif choice == 2:
                fuzzed = list(plain.values())
            else:
                fuzzed = {}
            expect = MISSING
            who = "actions"
        else:
            agent = live[int(rng.integers(len(live)))]
            pool = action_pool(rng)
            value = pool[int(rng.integers(len(pool)))]
            fuzzed[agent] = value
            expect = canonical_action(value)
            who = f"action of {agent}"
            if expect is not MISSING:
                plain[agent] = expect
        before = _env_snapshot(subject)
        what = f"case {case}: {fuzzed!r}"[:300]
        try:
            subject.step(fuzzed)
        except ERRORS as exc:
            if expect is not MISSING:
                tally.fail("actions", f"{what}: well-formed action refused: {exc}")
            elif who not in str(exc):
                tally.fail("actions", f"{what}: message does not name {who!r}: {exc}")
            elif _env_snapshot(subject) != before:
                tally.fail("actions", f"{what}: a refused step changed the env")
            else:
                tally.clear("actions")
            continue
        except Exception as exc:  # noqa: BLE001 - any other exception is unclear
            tally.fail("actions", f"{what}: unclear {type(exc).__name__}: {exc}")
            continue
        if expect is MISSING:
            tally.fail("actions", f"{what}: malformed action accepted")
            restart()
            continue
        twin.step(plain)
        if _env_snapshot(subject) != _env_snapshot(twin):
            tally.fail("actions", f"{what}: differs from its twin")
            restart()
        else:
            tally.valid("actions")
    # stepping before reset, and after the episode's end
    fresh = pursuit_env.parallel_env(scenario="open", max_time=0.24)
    for stage, match in (("before reset", "before reset()"), ("after the end", "finished")):
        try:
            fresh.step({a: np.zeros(2) for a in fresh.possible_agents})
            tally.fail("actions", f"step {stage} accepted")
        except Exception as exc:  # noqa: BLE001 - only a RuntimeError naming reset is clear
            if isinstance(exc, RuntimeError) and match in str(exc):
                tally.clear("actions")
            else:
                tally.fail("actions", f"step {stage}: {type(exc).__name__}: {exc}")
        fresh.reset(seed=0)
        fresh.step({a: np.zeros(2) for a in fresh.agents})


# ---------------------------------------------------------------- env keywords
# field -> (kind, a valid base value); kinds: number (float in range), count (int),
# flag (bool), per (number or one per pursuer), choice (one of strings)
KEYWORDS: dict[str, tuple[str, Any]] = {
    "n_pursuers": ("count", 3),
    "pursuer_radius": ("per", 0.25),
    "evader_radius": ("number", 0.25),
    "capture_radius": ("number", 0.8),
    "pursuer_speed": ("per", 0.5),
    "evader_speed": ("number", 0.2),
    "pursuer_accel": ("per", 1.5),
    "evader_accel": ("number", 1.5),
    "pursuer_jerk": ("per", 4.0),
    "evader_jerk": ("number", 4.0),
    "dt": ("number", 0.2),
    "max_time": ("number", 50.0),
    "max_cycles": ("count", 40),
    "physics_substeps": ("count", 5),
    "sensing_range": ("number", 4.0),
    "n_obstacle_obs": ("count", 3),
    "spawn_clearance": ("number", 0.1),
    "clearance_margin": ("number", 0.4),
    "reward_progress": ("number", 1.5),
    "reward_own_progress": ("number", 0.5),
    "reward_clearance": ("number", 0.25),
    "reward_encirclement": ("number", 0.5),
    "reward_capture": ("number", 8.0),
    "reward_escape": ("number", 8.0),
    "reward_collision": ("number", 2.0),
    "end_on_contact": ("flag", True),
    "dynamics": ("choice", "double"),
    "evader_dynamics": ("choice", "triple"),
    "init": ("choice", "not_encircled"),
    "space_limit": ("box", (-30.0, -30.0, 50.0, 50.0)),
}


def keyword_pool(rng: np.random.Generator, kind: str, base: Any) -> list[tuple[Any, Any, bool]]:
    """(value, canonical twin value or MISSING, must_accept) for one keyword."""
    out: list[tuple[Any, Any, bool]] = []
    if kind in ("number", "per", "count"):
        for v, must in number_pool(rng, float(base)):
            c = canonical_number(v)
            if kind == "count":
                c = c if isinstance(c, int) else MISSING
                must = must and isinstance(c, int)
            out.append((v, c, must))
        if kind == "count":
            out += [(np.int32(base), int(base), True), (float(base), MISSING, False)]
        if kind == "per":
            n = 3
            out += [
                ([base] * n, [float(base)] * n, True),
                (np.full(n, base, np.float32), [float(np.float32(base))] * n, True),
                ([base] * (n + 1), MISSING, False),
                ([base, str(base), base], MISSING, False),
                ([base, True, base], MISSING, False),
                ([base, math.nan, base], MISSING, False),
            ]
    elif kind == "flag":
        out += [(True, True, True), (np.bool_(False), False, True), (1, MISSING, False)]
        out += [("yes", MISSING, False), (None, MISSING, False)]
    elif kind == "choice":
        out += [(base, base, True), (base.upper(), MISSING, False), (3, MISSING, False)]
        out += [([base], MISSING, False), (b"single", MISSING, False)]
    elif kind == "box":
        b = list(base)
        out += [
            (tuple(b), tuple(b), True),
            ([int(x) for x in b], tuple(float(int(x)) for x in b), True),
            (np.array(b, np.float32), tuple(float(np.float32(x)) for x in b), True),
            ("1234", MISSING, False),
            (b[:3], MISSING, False),
            ([b[0], b[1], str(b[2]), b[3]], MISSING, False),
            ([b[0], b[1], math.inf, b[3]], MISSING, False),
            ([b[2], b[1], b[0], b[3]], MISSING, False),
            ([b[0], b[1], True, b[3]], MISSING, False),
            ([5.0, 5.0, 5.0 + 1e-12, 5.0 + 1e-12], MISSING, False),
            ([500.0, 500.0, 501.0, 501.0], MISSING, False),
            ({"x_min": 0}, MISSING, False),
            (42, MISSING, False),
            (None, None, True),
        ]
    return out


def _rollout(env: Any, seed: int, steps: int = 3) -> list[bytes]:
    out = []
    obs, _ = env.reset(seed=seed)
    out.append(repr(sorted((a, o.tobytes()) for a, o in obs.items())).encode())
    for k in range(steps):
        if not env.agents:
            break
        acts = {a: np.array([math.cos(k + j), math.sin(k + j)]) for j, a in enumerate(env.agents)}
        obs, rew, term, trunc, _ = env.step(acts)
        out.append(env.state().tobytes() + repr(sorted(rew.items())).encode())
        out.append(repr((sorted(term.items()), sorted(trunc.items()))).encode())
    return out


OPTIONAL = {f.name: f.default is None for f in dataclasses.fields(pursuit_env.EnvConfig)}


def run_keywords(tally: Tally, seed: int, cases: int) -> None:
    rng = np.random.default_rng(seed)
    keys = sorted(KEYWORDS)
    base_kw = {"scenario": "two_obstacles", "n_pursuers": 3}
    for case in range(cases):
        key = keys[int(rng.integers(len(keys)))]
        kind, base = KEYWORDS[key]
        pool = keyword_pool(rng, kind, base)
        value, canon, must = pool[int(rng.integers(len(pool)))]
        if value is None and OPTIONAL[key]:  # None: the scenario's or the paper's default
            canon, must = None, True
        kw = {**base_kw, key: value}
        what = f"case {case}: {key}={value!r}"[:200]
        with _quiet():
            try:
                env = pursuit_env.parallel_env(**kw)
                got = _rollout(env, seed=case)
            except ERRORS as exc:
                if must:
                    tally.fail("keywords", f"{what}: valid input refused: {exc}")
                elif not names_field(exc, key) and "spawn box" not in str(exc):
                    tally.fail("keywords", f"{what}: message does not name {key}: {exc}")
                else:
                    tally.clear("keywords")
                continue
            except Exception as exc:  # noqa: BLE001
                tally.fail("keywords", f"{what}: unclear {type(exc).__name__}: {exc}")
                continue
            if canon is MISSING:
                tally.fail("keywords", f"{what}: malformed value accepted")
                continue
            twin = pursuit_env.parallel_env(**{**base_kw, key: canon})
            if _rollout(twin, seed=case) != got:
                tally.fail("keywords", f"{what}: differs from its twin {key}={canon!r}")
            elif not all(np.isfinite(np.frombuffer(env.state().tobytes(), np.float32))):
                tally.fail("keywords", f"{what}: non-finite state")
            else:
                tally.valid("keywords")


# ---------------------------------------------------------------- scenario files
BASE_SCENE: dict[str, Any] = {
    "name": "fuzz",
    "description": "two blocks, an L and a shuttle",
    "spawn_box": [0, 0, 20, 20],
    "space_limit": [-20, -20, 40, 40],
    "defaults": {"n_pursuers": 3, "dt": 0.2, "pursuer_speed": 0.4, "evader_speed": 0.2},
    "obstacles": [
        {"name": "a", "vertices": [[5, 5], [7, 5], [7, 7], [5, 7]]},
        {
            "name": "L",
            "parts": [[[10, 10], [12, 10], [12, 11], [10, 11]], [[10, 11], [11, 11], [11, 13]]],
        },
    ],
    "moving_obstacles": [
        {
            "name": "m",
            "vertices": [[0, 16], [1, 16], [1, 17], [0, 17]],
            "path": [6, 0],
            "speed": 0.5,
        }
    ],
}
STRING_KEYS = {"name", "description"}


def leaf_paths(data: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path (keys and indices) into ``data``, containers included."""
    out = [prefix] if prefix else []
    if isinstance(data, dict):
        for k, v in data.items():
            out += leaf_paths(v, (*prefix, k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            out += leaf_paths(v, (*prefix, i))
    return out


def path_text(path: tuple) -> str:
    """``('obstacles', 1, 'parts', 0)`` as ``obstacles[1].parts[0]``."""
    s = ""
    for p in path:
        s += f"[{p}]" if isinstance(p, int) else (f".{p}" if s else p)
    return s


def get(data: Any, path: tuple) -> Any:
    for p in path:
        data = data[p]
    return data


def put(data: Any, path: tuple, value: Any) -> None:
    get(data, path[:-1])[path[-1]] = value


def toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return (
            "nan"
            if math.isnan(v)
            else ("inf" if v == math.inf else "-inf" if v < 0 and math.isinf(v) else repr(v))
        )
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def to_toml(data: dict[str, Any]) -> str:
    """A small TOML writer for scenario data (tables and arrays of tables)."""
    lines = []
    for k, v in data.items():
        if not isinstance(v, dict) and not (
            isinstance(v, list) and v and all(isinstance(x, dict) for x in v)
        ):
            lines.append(f"{json.dumps(k)} = {toml_value(v)}")
    for k, v in data.items():
        if isinstance(v, dict):
            lines.append(f"[{json.dumps(k)}]")
            lines += [f"{json.dumps(a)} = {toml_value(b)}" for a, b in v.items()]
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for item in v:
                lines.append(f"[[{json.dumps(k)}]]")
                lines += [f"{json.dumps(a)} = {toml_value(b)}" for a, b in item.items()]
    return "\n".join(lines) + "\n"


def scene_value_pool(rng: np.random.Generator, old: Any) -> list[Any]:
    """Replacement values for a scenario entry: right and wrong types, odd numbers."""
    x = float(rng.uniform(-3, 25))
    return [
        x,
        int(x),
        str(x),
        True,
        math.nan,
        math.inf,
        10.0 ** float(rng.uniform(7, 300)),
        -1.0,
        0,
        [],
        [x],
        [x, x],
        [[x, x]],
        {"x": x},
        "none",
        "",
        None,
        [[0, 0], [1e-5, 0], [1e-5, 1e-5], [0, 1e-5]],
        [[0, 0], [4, 0], [4, 4], [2, 1], [0, 4]],
        [[0, 0], [1, 0], [1, 1], [0, 1]],
        [1, 2, 3, 4],
        [0, 0, 20, "20"],
    ]


def well_formed_scene(data: Any) -> Any:
    """The canonical twin of scenario data, or MISSING if an entry has the wrong type.

    Numbers go to floats (``n_pursuers`` stays an int); a value of the wrong type
    anywhere makes the whole file malformed.
    """

    def num(v: Any) -> Any:
        c = plain_number(v)
        return MISSING if c is MISSING else float(c)

    def points(v: Any, size: int | None = None) -> Any:
        if not isinstance(v, list) or (size is not None and len(v) != size):
            return MISSING
        out = [num(x) for x in v]
        return MISSING if any(o is MISSING for o in out) else out

    def polygon(v: Any) -> Any:
        if not isinstance(v, list):
            return MISSING
        out = [points(p, 2) for p in v]
        return MISSING if any(o is MISSING for o in out) else out

    if not isinstance(data, dict):
        return MISSING
    out: dict[str, Any] = {}
    for key, v in data.items():
        if key in STRING_KEYS:
            if not isinstance(v, str):
                return MISSING
            out[key] = v
        elif key in ("spawn_box", "pursuer_spawn", "evader_spawn"):
            out[key] = points(v, 4)
        elif key == "space_limit":
            out[key] = v if isinstance(v, str) and v.lower() == "none" else points(v, 4)
        elif key == "defaults":
            if not isinstance(v, dict):
                return MISSING
            d = {}
            for dk, dv in v.items():
                if dk == "n_pursuers":
                    c = plain_number(dv)
                    d[dk] = c if isinstance(c, int) else MISSING
                else:
                    d[dk] = num(dv)
                if d[dk] is MISSING:
                    return MISSING
            out[key] = d
        elif key == "obstacles":
            if not isinstance(v, list):
                return MISSING
            obs = []
            for ob in v:
                if not isinstance(ob, dict):
                    return MISSING
                o: dict[str, Any] = {}
                for ok, ov in ob.items():
                    if ok == "name":
                        o[ok] = ov if isinstance(ov, str) else MISSING
                    elif ok == "vertices":
                        o[ok] = polygon(ov)
                    elif ok == "parts":
                        if not isinstance(ov, list):
                            return MISSING
                        o[ok] = [polygon(p) for p in ov]
                        if any(p is MISSING for p in o[ok]):
                            return MISSING
                    else:
                        return MISSING
                    if o[ok] is MISSING:
                        return MISSING
                obs.append(o)
            out[key] = obs
        elif key == "moving_obstacles":
            if not isinstance(v, list):
                return MISSING
            movers = []
            for mo in v:
                if not isinstance(mo, dict):
                    return MISSING
                m: dict[str, Any] = {}
                for mk, mv in mo.items():
                    m[mk] = {
                        "name": lambda x: x if isinstance(x, str) else MISSING,
                        "vertices": polygon,
                        "path": lambda x: points(x, 2),
                        "speed": num,
                        "phase": num,
                    }.get(mk, lambda x: MISSING)(mv)
                    if m[mk] is MISSING:
                        return MISSING
                movers.append(m)
            out[key] = movers
        else:
            return MISSING
        if out[key] is MISSING:
            return MISSING
    return out


def run_scenarios(tally: Tally, seed: int, cases: int, folder: Path) -> None:
    rng = np.random.default_rng(seed)
    paths = leaf_paths(BASE_SCENE)
    for case in range(cases):
        data = copy.deepcopy(BASE_SCENE)
        path = paths[int(rng.integers(len(paths)))]
        pool = scene_value_pool(rng, get(data, path))
        value = pool[int(rng.integers(len(pool)))]
        if value is None:  # a key left out
            get(data, path[:-1]).pop(path[-1]) if isinstance(path[-1], str) else put(
                data, path, value
            )
        else:
            put(data, path, value)
        suffix = ".toml" if case % 2 else ".json"
        try:
            text = to_toml(data) if suffix == ".toml" else json.dumps(data)
        except TypeError:  # None inside a list: TOML cannot say it, JSON can
            suffix, text = ".json", json.dumps(data)
        file = folder / f"s{seed}_{case}{suffix}"
        file.write_bytes((b"\xef\xbb\xbf" if case % 5 == 0 else b"") + text.encode())
        key = path_text(path)
        top = key.split("[")[0].split(".")[0]
        what = f"case {case}: {key} = {value!r} ({suffix})"
        canon = well_formed_scene(data)
        with _quiet():
            try:
                scenario = pursuit_env.load_scenario(str(file))
            except ERRORS as exc:
                msg = str(exc)
                prefixes = [path_text(path[:k]) for k in range(1, len(path) + 1)]
                if str(file) not in msg or not any(p in msg for p in prefixes):
                    tally.fail("scenarios", f"{what}: message lacks the file or {top}: {msg}")
                else:
                    tally.clear("scenarios")
                continue
            except Exception as exc:  # noqa: BLE001
                tally.fail("scenarios", f"{what}: unclear {type(exc).__name__}: {exc}")
                continue
            try:  # the defaults are checked when an env is made from the scenario
                env = pursuit_env.parallel_env(scenario=scenario)
                got = _rollout(env, seed=case)
            except ERRORS as exc:
                msg = str(exc)
                if top == "defaults" and (str(file) not in msg or "defaults" not in msg):
                    tally.fail("scenarios", f"{what}: defaults error lacks file or key: {msg}")
                elif str(file) in msg or top in msg or "spawn box" in msg or "dt=" in msg:
                    tally.clear("scenarios")
                else:
                    tally.fail("scenarios", f"{what}: env refusal names neither file nor key")
                continue
            if canon is MISSING:
                tally.fail("scenarios", f"{what}: malformed file accepted")
                continue
            twin = scenario_from_dict(canon, name=file.stem)
            want = _rollout(pursuit_env.parallel_env(scenario=twin), seed=case)
            if got != want:
                tally.fail("scenarios", f"{what}: differs from its in-code twin")
            else:
                tally.valid("scenarios")
    # whole-file cases: empty, not a table, garbage, deep nesting
    for k, (suffix, raw) in enumerate(
        [
            (".toml", b""),
            (".json", b"{}"),
            (".json", b"[1, 2]"),
            (".json", b"\xff\xfe\x00garbage"),
            (".json", b"[" * 100_000),
            (".toml", b"\xef\xbb\xbf"),
        ]
    ):
        file = folder / f"whole{seed}_{k}{suffix}"
        file.write_bytes(raw)
        try:
            pursuit_env.load_scenario(str(file))
            tally.fail("scenarios", f"whole file {raw[:20]!r} accepted")
        except ERRORS as exc:
            (
                tally.clear("scenarios")
                if str(file) in str(exc)
                else tally.fail("scenarios", str(exc))
            )
        except Exception as exc:  # noqa: BLE001
            tally.fail("scenarios", f"whole file {raw[:20]!r}: {type(exc).__name__}")


# ---------------------------------------------------------------- policy parameters
# policy -> {parameter: (kind, valid base)}; kinds as for keywords
POLICY_PARAMS: dict[str, dict[str, tuple[str, Any]]] = {
    "becbvc": {
        "margin": ("number", 0.01),
        "grid": ("number", 0.5),
        "density_scale": ("number", 2.0),
        "delta_floor": ("number", 0.1),
        "blocked_window": ("number", 6.0),
        "shrink": ("choice", "paper"),
        "density": ("choice", "uniform"),
        "record_trace": ("flag", False),
    },
    "becbvc-mpc": {
        "w_jerk": ("number", 0.01),
        "w_goal": ("number", 2.0),
        "n_ctrl": ("count", 9),
        "sides": ("count", 8),
        "span_steps": ("count", 2),
        "plan_margin": ("number", 0.03),
    },
    "oavc": {"sigma": ("number", 1.5), "gain": ("number", 2.0), "margin": ("number", 0.01)},
    "am": {"edge_tol": ("number", 1e-5)},
    "sh": {"slow_evader": ("choice", "clip")},
    "random": {"hold": ("number", 1.0), "speed_fraction": ("number", 0.5)},
    "pfp": {"k_e": ("number", 2.0), "kappa": ("number", 2.0), "c": ("number", 0.5)},
}


def optional_parameter(name: str, key: str) -> bool:
    """Whether the policy's parameter ``key`` defaults to None (None then means "default")."""
    module, attr = agents.POLICIES[name].split(":")
    cls = getattr(importlib.import_module(module), attr)
    param = inspect.signature(cls.__init__).parameters.get(key)
    return param is not None and param.default is None


def _act(policy: Any, view: Any) -> bytes:
    policy.reset(seed=0)
    return np.asarray(policy.act(view), dtype=np.float64).tobytes()


def run_policies(tally: Tally, seed: int, cases: int) -> None:
    rng = np.random.default_rng(seed)
    env = pursuit_env.parallel_env(scenario="dense")
    env.reset(seed=seed)
    for _ in range(3):
        env.step({a: np.array([0.5, 0.5]) for a in env.agents})
    pairs = [(p, k) for p, ks in POLICY_PARAMS.items() for k in ks]
    for case in range(cases):
        name, key = pairs[int(rng.integers(len(pairs)))]
        kind, base = POLICY_PARAMS[name][key]
        pool = keyword_pool(rng, kind, base)
        value, canon, must = pool[int(rng.integers(len(pool)))]
        if value is None and optional_parameter(name, key):
            canon, must = None, True
        what = f"case {case}: {name}({key}={value!r})"[:200]
        view = env.view("evader_0" if name in ("random", "pfp") else "pursuer_0")
        with _quiet():
            try:
                pol = pursuit_env.make_registered_policy(name, **{key: value})
                got = _act(pol, view)
            except ERRORS as exc:
                if must:
                    tally.fail("policies", f"{what}: valid parameter refused: {exc}")
                elif key not in str(exc):
                    tally.fail("policies", f"{what}: message does not name {key}: {exc}")
                else:
                    tally.clear("policies")
                continue
            except Exception as exc:  # noqa: BLE001
                tally.fail("policies", f"{what}: unclear {type(exc).__name__}: {exc}")
                continue
            if canon is MISSING:
                tally.fail("policies", f"{what}: malformed parameter accepted")
                continue
            twin = pursuit_env.make_registered_policy(name, **{key: canon})
            if _act(twin, view) != got:
                tally.fail("policies", f"{what}: differs from its twin {key}={canon!r}")
            elif not np.isfinite(np.frombuffer(got)).all():
                tally.fail("policies", f"{what}: non-finite action")
            else:
                tally.valid("policies")


# ---------------------------------------------------------------- --resume files
ENDINGS = ("captured", "escaped", "timeout", "collided")


def good_trial_row(rng: np.random.Generator, k: int) -> dict[str, Any]:
    """A trials.csv row as pursuit-eval writes it (every field consistent)."""
    from eval.grid import COLUMNS

    outcome = ENDINGS[int(rng.integers(len(ENDINGS)))]
    hits = int(rng.integers(0, 3))
    m = int(rng.integers(1, 4))
    caught = m if outcome == "captured" else int(rng.integers(0, m))
    row = dict.fromkeys(COLUMNS)
    row.update(
        method="becbvc", evader="gp", scenario="open", n_pursuers=3, init="any", seed=k,
        outcome=outcome, success=int(outcome == "captured" and hits == 0),
        capture_time=float(rng.uniform(1, 90)) if outcome == "captured" else math.nan,
        encirclement_time=math.nan if rng.random() < 0.3 else float(rng.uniform(0, 50)),
        min_obstacle_distance=math.inf, min_pursuer_distance=float(rng.uniform(0.6, 5)),
        collisions=hits, steps=int(rng.integers(1, 500)), escapable=int(rng.integers(2)),
        wall_time=float(rng.uniform(0, 3)), n_evaders=m, evaders_captured=caught,
        captured_fraction=caught / m,
    )  # fmt: skip
    return row


def row_is_consistent(r: dict[str, str]) -> bool:
    """The oracle: what a trial that ran always satisfies (independent of eval.grid)."""
    try:
        ints = {k: int(r[k]) for k in ("n_pursuers", "seed", "success", "collisions", "steps",
                                      "escapable", "n_evaders", "evaders_captured")}  # fmt: skip
        t, frac, wall = (
            float(r["capture_time"]),
            float(r["captured_fraction"]),
            float(r["wall_time"]),
        )
        for k in ("encirclement_time", "min_obstacle_distance", "min_pursuer_distance"):
            float(r[k])
    except (TypeError, ValueError):
        return False
    won = r["outcome"] == "captured" and ints["collisions"] == 0
    m, c = ints["n_evaders"], ints["evaders_captured"]
    return (
        r["outcome"] in ENDINGS
        and all(r[k] for k in ("method", "evader", "scenario", "init"))
        and ints["success"] == int(won)
        and ints["escapable"] in (0, 1)
        and min(ints["seed"], ints["collisions"], ints["steps"], c) >= 0
        and min(ints["n_pursuers"], m) >= 1
        and c <= m
        and (r["outcome"] != "captured" or c == m)
        and (r["outcome"] == "captured") == (t >= 0)
        and math.isclose(frac, c / m, rel_tol=1e-9, abs_tol=1e-12)
        and wall >= 0
    )


RESUME_VALUES = ["", "0", "1", "2", "-1", "nan", "inf", "-0.5", "3.5", "x", "captured",
                 "escaped", "running", "timeout", "\u00e9", "1e400", "0x10", " 1"]  # fmt: skip


def run_resume_files(tally: Tally, seed: int, cases: int, folder: Path) -> None:
    """Corrupted trials.csv files: refused naming the file, or every row read is sound."""
    import csv
    import io

    from eval.grid import COLUMNS, TrialsFileError, TrialsWriter, read_trials

    rng = np.random.default_rng(seed)
    kinds = ["field", "field", "field", "bytes", "flip", "cut", "nul", "folder", "header",
             "extra", "duplicate", "none"]  # fmt: skip
    for case in range(cases):
        path = folder / f"r{seed}_{case}" / "trials.csv"
        path.parent.mkdir(parents=True)
        w = TrialsWriter(path)
        for k in range(5):
            w.write(good_trial_row(rng, k))
        w.close()
        kind = kinds[int(rng.integers(len(kinds)))]
        data = path.read_bytes()
        lines = data.decode().splitlines(keepends=True)
        what = f"case {case}: {kind}"
        if kind == "field":
            i, col = int(rng.integers(1, len(lines))), int(rng.integers(len(COLUMNS)))
            row = next(csv.reader([lines[i]]))
            row[col] = RESUME_VALUES[int(rng.integers(len(RESUME_VALUES)))]
            buf = io.StringIO()
            csv.writer(buf, lineterminator="\n").writerow(row)
            lines[i] = buf.getvalue()
            what += f" line {i + 1} {COLUMNS[col]}={row[col]!r}"
            path.write_text("".join(lines))
        elif kind == "bytes":
            path.write_bytes(rng.bytes(int(rng.integers(1, 3000))))
        elif kind == "flip":
            b = bytearray(data)
            b[int(rng.integers(len(b)))] = int(rng.integers(256))
            path.write_bytes(bytes(b))
        elif kind == "cut":
            path.write_bytes(data[: int(rng.integers(len(data)))])
        elif kind == "nul":
            path.write_bytes(data[:100] + b"\x00" + data[100:])
        elif kind == "folder":
            path.unlink()
            path.mkdir()
        elif kind == "header":
            path.write_text(lines[0].replace("success", "succes") + "".join(lines[1:]))
        elif kind == "extra":
            path.write_text("".join(lines) + lines[1].rstrip("\n") + ",extra\n")
        elif kind == "duplicate":
            path.write_text("".join(lines) + lines[2])
        try:
            rows = read_trials(path, whole_lines=True)
        except TrialsFileError as exc:
            if str(path) not in str(exc) or "\n" in str(exc):
                tally.fail("resume", f"{what}: message lacks the file or is not one line: {exc}")
            else:
                tally.clear("resume")
            continue
        except Exception as exc:  # noqa: BLE001
            tally.fail("resume", f"{what}: unclear {type(exc).__name__}: {exc}")
            continue
        keys = [tuple(r[k] for k in ("method", "evader", "scenario", "n_pursuers", "init", "seed"))
                for r in rows]  # fmt: skip
        bad = [r for r in rows if not row_is_consistent(r)]
        if bad or len(set(keys)) != len(keys):
            tally.fail("resume", f"{what}: accepted a contradictory or repeated row {bad[:1]}")
        else:
            tally.valid("resume")


# ---------------------------------------------------------------- scenario spawn boxes
BOX_KEYS = ("spawn_box", "pursuer_spawn", "evader_spawn")


def run_spawn_boxes(tally: Tally, seed: int, cases: int, folder: Path) -> None:
    """Random spawn boxes in TOML and JSON files: one smaller than a body must be refused."""
    rng = np.random.default_rng(seed)
    body = 0.6  # the default radii: 0.3 m
    for case in range(cases):
        data: dict[str, Any] = {"space_limit": [-100, -100, 100, 100]}
        for key in BOX_KEYS:
            if key != "spawn_box" and rng.random() < 0.3:
                continue  # the team starts in spawn_box
            x0, y0 = rng.uniform(-40, 40, 2).round(2)
            side = rng.choice([0.05, 0.1, 0.3, 0.59, 0.6, 0.61, 1.0, 3.0, 10.0, 25.0], 2)
            if rng.random() < 0.5:
                side = [float(side[0]), float(rng.choice([10.0, 20.0]))]
            data[key] = [float(x0), float(y0), float(x0 + side[0]), float(y0 + side[1])]
        suffix = ".toml" if case % 2 else ".json"
        text = to_toml(data) if suffix == ".toml" else json.dumps(data)
        file = folder / f"b{seed}_{case}{suffix}"
        file.write_text(text)
        small = [k for k in BOX_KEYS if k in data and min(
            data[k][2] - data[k][0], data[k][3] - data[k][1]) < body]  # fmt: skip
        what = f"case {case}: {data} ({suffix})"
        with _quiet():
            try:
                env = pursuit_env.parallel_env(scenario=str(file), n_pursuers=1)
                env.reset(seed=case)
            except ERRORS as exc:
                msg = str(exc)
                if small and not (str(file) in msg and any(f"{k}=" in msg for k in small)):
                    tally.fail("spawn boxes", f"{what}: refusal does not name {small}: {msg}")
                elif not small and not any(k in msg for k in ("n_pursuers", "n_evaders", "spawn")):
                    tally.fail("spawn boxes", f"{what}: unclear refusal: {msg}")
                else:
                    tally.clear("spawn boxes")
                continue
            except Exception as exc:  # noqa: BLE001
                tally.fail("spawn boxes", f"{what}: unclear {type(exc).__name__}: {exc}")
                continue
            if small:
                tally.fail("spawn boxes", f"{what}: a box smaller than a body was accepted")
            else:
                tally.valid("spawn boxes")


# ---------------------------------------------------------------- seeds and options
def run_seeds_options(tally: Tally, seed: int, cases: int) -> None:
    """Seeds and reset options through ``parallel_env.reset`` and ``vector_env.reset``.

    A seed must be None or an int >= 0; options must be a dict, its ``positions`` checked,
    other keys ignored with a warning (PettingZoo's own API tests pass ``{"options": 1}``).
    A refused reset leaves the env's state as it was.
    """
    rng = np.random.default_rng(seed)
    envs = [pursuit_env.parallel_env(scenario="open"), pursuit_env.vector_env(2, scenario="open")]
    for e in envs:
        e.reset(seed=0)
    seeds = [0, 1, 7, 2**40, -1, -5, 1.5, 1.0, "7", True, None, np.int64(3), np.int64(-3),
             np.float64(2.0), [1], complex(1, 0), 10**30]  # fmt: skip
    options = [None, {}, {"positions": None}, {"bogus_option": 1}, {"positions": 1, "x": 2},
               [("positions", 1)], "positions", {3: 1}]  # fmt: skip
    for case in range(cases):
        env = envs[case % 4 // 2]
        before = env.state().copy()
        if case % 2:
            v = seeds[int(rng.integers(len(seeds)))]
            ok = v is None or (isinstance(v, (int, np.integer)) and not isinstance(v, bool)
                               and v >= 0)  # fmt: skip
            kw, what, msg = {"seed": v}, f"seed {v!r}", "seed must be an int >= 0"
        else:
            v = options[int(rng.integers(len(options)))]
            ok = v is None or (isinstance(v, dict) and "positions" not in v)
            kw, what = {"seed": 0, "options": v}, f"options {v!r}"
            msg = "options['positions']" if isinstance(v, dict) else "options must be a dict"
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # unknown option keys: a warning, tested apart
                env.reset(**kw)
        except ValueError as exc:
            if ok or msg not in str(exc):
                tally.fail("seeds/options", f"case {case}: {what}: {exc}")
            elif not np.array_equal(env.state(), before):
                tally.fail("seeds/options", f"case {case}: {what}: refused, state changed")
            else:
                tally.clear("seeds/options")
            continue
        except Exception as exc:  # noqa: BLE001
            tally.fail("seeds/options", f"case {case}: {what}: unclear {type(exc).__name__}")
            continue
        if not ok:
            tally.fail("seeds/options", f"case {case}: {what} accepted")
        else:
            tally.valid("seeds/options")


# ---------------------------------------------------------------- vector action dtypes
def run_action_dtypes(tally: Tally, seed: int, cases: int) -> None:
    """Batched action arrays of every dtype through ``vector_env.step``.

    Integer and float arrays of ``(N, 2)`` with finite values step; boolean, complex,
    string, object and time arrays, other shapes and NaN or inf are refused naming the
    agent, and no world moves.
    """
    rng = np.random.default_rng(seed)
    n_envs = 3
    venv = pursuit_env.vector_env(n_envs, scenario="open", n_pursuers=2, max_cycles=10**6)
    venv.reset(seed=seed)
    dtypes = ["?", "b", "B", "i", "l", "u2", "e", "f", "d", "F", "D", "O", "U3", "S3", "m8[s]"]
    for case in range(cases):
        dt = np.dtype(dtypes[int(rng.integers(len(dtypes)))])
        shp = (n_envs, 2) if rng.random() < 0.8 else (n_envs, 3)
        acts = {a: np.zeros((n_envs, 2)) for a in venv.possible_agents}
        bad_agent = venv.possible_agents[int(rng.integers(len(venv.possible_agents)))]
        x = np.zeros(shp, dt)
        if dt.kind in "fc" and rng.random() < 0.3:
            x.flat[int(rng.integers(x.size))] = rng.choice([np.nan, np.inf, -np.inf])
        acts[bad_agent] = x
        ok = dt.kind in "iuf" and shp == (n_envs, 2) and (dt.kind != "f" or np.isfinite(x).all())
        before = venv.state().copy()
        try:
            venv.step(acts)
        except ValueError as exc:
            if ok or bad_agent not in str(exc):
                tally.fail("action dtypes", f"case {case}: {dt} {shp}: {exc}")
            elif not np.array_equal(venv.state(), before):
                tally.fail("action dtypes", f"case {case}: {dt} {shp}: refused, worlds moved")
            else:
                tally.clear("action dtypes")
            continue
        except Exception as exc:  # noqa: BLE001
            tally.fail("action dtypes", f"case {case}: {dt} {shp}: unclear {type(exc).__name__}")
            continue
        if not ok:
            tally.fail("action dtypes", f"case {case}: {dt} {shp} accepted")
        else:
            tally.valid("action dtypes")


# ---------------------------------------------------------------- the tests
FAST = {
    "actions": 350,
    "keywords": 300,
    "scenarios": 300,
    "policies": 150,
    "resume": 200,
    "spawn boxes": 150,
    "seeds/options": 100,
    "action dtypes": 100,
}
RUNNERS: dict[str, Callable[..., None]] = {
    "actions": run_actions,
    "keywords": run_keywords,
    "scenarios": run_scenarios,
    "policies": run_policies,
    "resume": run_resume_files,
    "spawn boxes": run_spawn_boxes,
    "seeds/options": run_seeds_options,
    "action dtypes": run_action_dtypes,
}
NEEDS_FOLDER = ("scenarios", "resume", "spawn boxes")


def run_all(seed: int, scale: int, folder: Path) -> Tally:
    tally = Tally()
    for family, n in FAST.items():
        extra = (folder,) if family in NEEDS_FOLDER else ()
        RUNNERS[family](tally, seed, n * scale, *extra)
    return tally


@pytest.fixture(scope="module")
def fuzz(tmp_path_factory: pytest.TempPathFactory) -> Tally:
    return run_all(seed=20261216, scale=1, folder=tmp_path_factory.mktemp("fuzz"))


@pytest.mark.parametrize("family", list(FAST))
def test_every_case_is_clear_or_valid(fuzz, family):
    failures = [f for f in fuzz.failures if f.startswith(f"[{family}]")]
    assert not failures, f"{len(failures)} failures ({fuzz.line()}):\n" + "\n".join(failures[:15])
    assert fuzz.total(family) >= FAST[family]
    # both outcomes occur: the pools hold valid inputs and malformed ones
    assert fuzz.counts[family, "clear"] > 0 and fuzz.counts[family, "valid"] > 0, fuzz.line()


def test_fuzz_summary(fuzz):
    print("\n" + fuzz.line())
    assert fuzz.total() >= 1000, fuzz.line()
    assert not fuzz.failures, fuzz.line()


@pytest.mark.full
def test_fuzz_ten_times_more(tmp_path):
    tally = run_all(seed=7, scale=10, folder=tmp_path)
    print("\n" + tally.line())
    assert not tally.failures, f"{tally.line()}\n" + "\n".join(tally.failures[:20])
