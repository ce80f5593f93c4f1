"""Scenarios: built-in arenas by name, or a user's TOML/JSON scenario file.

File format (TOML shown; JSON has the same keys)::

    name = "my_scene"                    # optional, default: the file's stem
    description = "two blocks and a wall"
    spawn_box = [0, 0, 20, 20]           # x_min, y_min, x_max, y_max [m]; optional,
                                         # default [0, 0, 20, 20]
    pursuer_spawn = [0, 0, 10, 20]       # optional, default spawn_box
    evader_spawn = [10, 0, 20, 20]       # optional, default spawn_box
    space_limit = [-20, -20, 40, 40]     # optional; "none" for no limit; default:
                                         # the spawn box grown by its size on every side

    [defaults]                           # optional env settings this scene suggests
    n_pursuers = 4
    n_evaders = 1                        # evaders m (docs/multi_evader.md)
    pursuer_radius = 0.3
    pursuer_speed = 0.3
    evader_speed = 0.2

    [[obstacles]]                        # a convex obstacle
    name = "block"
    vertices = [[2, 2], [4, 2], [4, 4], [2, 4]]

    [[obstacles]]                        # a non-convex obstacle as convex parts
    name = "L"
    parts = [[[8, 8], [12, 8], [12, 9], [8, 9]], [[8, 9], [9, 9], [9, 13], [8, 13]]]

    [[moving_obstacles]]                 # shuttles on a segment and back
    vertices = [[0, 5], [1, 5], [1, 6], [0, 6]]
    path = [10, 0]                       # [m]
    speed = 0.5                          # [m/s]
    phase = 0.0                          # in [0, 1)

Every spawn box (``spawn_box`` too, when both team boxes are given) must hold the body of
each robot that may start in it; the env refuses a smaller one when it is made
(``pursuit_env.config.resolve``: the radii are known only then).
"""

from __future__ import annotations

import json
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pursuit_env.scenarios.base import (
    Box,
    MovingObstacle,
    Obstacle,
    Scenario,
    check_box,
    grow_box,
)
from pursuit_env.scenarios.builtin import BUILTIN

__all__ = [
    "BUILTIN",
    "Box",
    "MovingObstacle",
    "Obstacle",
    "Scenario",
    "check_box",
    "grow_box",
    "load_scenario",
    "scenario_from_dict",
]

_TOP_KEYS = {
    "name",
    "description",
    "spawn_box",
    "pursuer_spawn",
    "evader_spawn",
    "space_limit",
    "defaults",
    "obstacles",
    "moving_obstacles",
}


def _items(value: Any, where: str) -> list[Any]:
    """``value`` as a list of entries; raise ValueError naming ``where`` otherwise."""
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, (list, tuple)):
        raise ValueError(f"{where} must be a list (an array of tables), got {value!r}")
    return list(value)


def _text(value: Any, where: str) -> str:
    if not isinstance(value, str):
        raise ValueError(f"{where} must be a string, got {value!r}")
    return value


def scenario_from_dict(data: Mapping[str, Any], name: str = "custom", source: str = "") -> Scenario:
    """Build and validate a Scenario from a parsed scenario file (see module doc).

    Every error is a ValueError that names the scenario (``source``, the file, when
    given) and the key path, e.g. ``obstacles[2].vertices[1][0]``.
    """
    where = f"scenario file {source!r}" if source else f"scenario {name}"
    if not isinstance(data, Mapping):
        raise ValueError(f"{where}: top level must be a table/object, got {type(data).__name__}")
    if not data:
        raise ValueError(
            f"{where} is empty; give at least a spawn_box or obstacles "
            f"(valid keys: {sorted(_TOP_KEYS)})"
        )
    unknown = sorted(str(k) for k in set(data) - _TOP_KEYS)
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; valid keys: {sorted(_TOP_KEYS)}")
    name = _text(data.get("name", name), f"{where}: name")
    obstacles = []
    for k, ob in enumerate(_items(data.get("obstacles", []), f"{where}: obstacles")):
        label = f"{where}: obstacles[{k}]"
        if not isinstance(ob, Mapping):
            raise ValueError(f"{label} must be a table with 'vertices' or 'parts', got {ob!r}")
        bad = sorted(str(x) for x in set(ob) - {"name", "vertices", "parts"})
        if bad:
            raise ValueError(f"{label}: unknown key(s) {bad}; valid: ['name', 'parts', 'vertices']")
        if ("vertices" in ob) == ("parts" in ob):
            raise ValueError(f"{label} needs exactly one of 'vertices' or 'parts'")
        ob_name = _text(ob.get("name", str(k)), f"{label}.name")
        if "vertices" in ob:
            parts, labels = [ob["vertices"]], [f"{label}.vertices"]
        else:
            parts = _items(ob["parts"], f"{label}.parts")
            labels = [f"{label}.parts[{j}]" for j in range(len(parts))]
        obstacles.append(Obstacle.make(parts, f"{label} ({ob_name})", labels))
    movers = []
    for k, mo in enumerate(_items(data.get("moving_obstacles", []), f"{where}: moving_obstacles")):
        label = f"{where}: moving_obstacles[{k}]"
        if not isinstance(mo, Mapping):
            raise ValueError(f"{label} must be a table, got {mo!r}")
        keys = {"name", "vertices", "path", "speed", "phase"}
        bad = sorted(str(x) for x in set(mo) - keys)
        if bad:
            raise ValueError(f"{label}: unknown key(s) {bad}; valid: {sorted(keys)}")
        for req in ("vertices", "path", "speed"):
            if req not in mo:
                raise ValueError(f"{label} needs '{req}'")
        _text(mo.get("name", ""), f"{label}.name")
        movers.append(
            MovingObstacle.make(
                mo["vertices"], mo["path"], mo["speed"], mo.get("phase", 0.0), label
            )
        )
    spawn = check_box(data.get("spawn_box", (0, 0, 20, 20)), f"{where}: spawn_box")
    ps = data.get("pursuer_spawn")
    es = data.get("evader_spawn")
    limit = data.get("space_limit")
    unbounded = isinstance(limit, str) and limit.lower() == "none"
    defaults = data.get("defaults", {})
    if not isinstance(defaults, Mapping):
        raise ValueError(f"{where}: defaults must be a table, got {defaults!r}")
    return Scenario(
        name=name,
        obstacles=tuple(obstacles),
        moving_obstacles=tuple(movers),
        spawn_box=spawn,
        pursuer_spawn=None if ps is None else check_box(ps, f"{where}: pursuer_spawn"),
        evader_spawn=None if es is None else check_box(es, f"{where}: evader_spawn"),
        space_limit=(
            None if (limit is None or unbounded) else check_box(limit, f"{where}: space_limit")
        ),
        unbounded=unbounded,
        defaults=dict(defaults),
        description=_text(data.get("description", ""), f"{where}: description"),
        source=source,
    )


def load_scenario(scenario: str | Path | Scenario) -> Scenario:
    """A Scenario from a built-in name, a ``.toml``/``.json`` path, or as given."""
    if isinstance(scenario, Scenario):
        return scenario
    key = str(scenario)
    if key in BUILTIN:
        return BUILTIN[key]()
    path = Path(key)
    if path.suffix.lower() not in (".toml", ".json"):
        raise ValueError(
            f"scenario={key!r} is neither a built-in scenario {sorted(BUILTIN)} nor a "
            ".toml/.json scenario file"
        )
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ValueError(f"scenario={key!r}: cannot read the file ({exc})") from None
    try:
        text = raw.decode("utf-8-sig")  # a UTF-8 byte-order mark before the text is fine
        if path.suffix.lower() == ".toml":
            data = tomllib.loads(text)
        else:
            data = json.loads(text)
    except (UnicodeDecodeError, tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"scenario={key!r}: not valid {path.suffix[1:].upper()}: {exc}") from None
    except RecursionError:
        raise ValueError(f"scenario={key!r}: nested too deeply to be a scenario file") from None
    return scenario_from_dict(data, name=path.stem, source=key)
