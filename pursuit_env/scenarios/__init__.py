"""Scenarios: built-in arenas by name, or a user's TOML/JSON scenario file.

File format (TOML shown; JSON has the same keys)::

    name = "my_scene"                    # optional, default: the file's stem
    description = "two blocks and a wall"
    spawn_box = [0, 0, 20, 20]           # x_min, y_min, x_max, y_max [m]
    pursuer_spawn = [0, 0, 10, 20]       # optional, default spawn_box
    evader_spawn = [10, 0, 20, 20]       # optional, default spawn_box
    space_limit = [-20, -20, 40, 40]     # optional; "none" for no limit; default:
                                         # the spawn box grown by its size on every side

    [defaults]                           # optional env settings this scene suggests
    n_pursuers = 4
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
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import tomllib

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


def scenario_from_dict(data: Mapping[str, Any], name: str = "custom") -> Scenario:
    """Build and validate a Scenario from a parsed scenario file (see module doc)."""
    if not isinstance(data, Mapping):
        raise ValueError(f"scenario {name}: top level must be a table/object")
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise ValueError(
            f"scenario {name}: unknown key(s) {unknown}; valid keys: {sorted(_TOP_KEYS)}"
        )
    name = str(data.get("name", name))
    obstacles = []
    for k, ob in enumerate(data.get("obstacles", [])):
        label = f"scenario {name}: obstacles[{k}]"
        if not isinstance(ob, Mapping):
            raise ValueError(f"{label} must be a table with 'vertices' or 'parts'")
        bad = sorted(set(ob) - {"name", "vertices", "parts"})
        if bad:
            raise ValueError(f"{label}: unknown key(s) {bad}")
        if ("vertices" in ob) == ("parts" in ob):
            raise ValueError(f"{label} needs exactly one of 'vertices' or 'parts'")
        parts = [ob["vertices"]] if "vertices" in ob else list(ob["parts"])
        obstacles.append(Obstacle.make(parts, f"{label} ({ob.get('name', k)})"))
    movers = []
    for k, mo in enumerate(data.get("moving_obstacles", [])):
        label = f"scenario {name}: moving_obstacles[{k}]"
        if not isinstance(mo, Mapping):
            raise ValueError(f"{label} must be a table")
        bad = sorted(set(mo) - {"name", "vertices", "path", "speed", "phase"})
        if bad:
            raise ValueError(f"{label}: unknown key(s) {bad}")
        for req in ("vertices", "path", "speed"):
            if req not in mo:
                raise ValueError(f"{label} needs '{req}'")
        movers.append(
            MovingObstacle.make(
                mo["vertices"],
                mo["path"],
                float(mo["speed"]),
                float(mo.get("phase", 0.0)),
                f"{label} ({mo.get('name', k)})",
            )
        )
    spawn = check_box(data.get("spawn_box", (0, 0, 20, 20)), f"scenario {name}: spawn_box")
    ps = data.get("pursuer_spawn")
    es = data.get("evader_spawn")
    limit = data.get("space_limit")
    unbounded = isinstance(limit, str) and limit.lower() == "none"
    defaults = data.get("defaults", {})
    if not isinstance(defaults, Mapping):
        raise ValueError(f"scenario {name}: defaults must be a table")
    return Scenario(
        name=name,
        obstacles=tuple(obstacles),
        moving_obstacles=tuple(movers),
        spawn_box=spawn,
        pursuer_spawn=None if ps is None else check_box(ps, f"scenario {name}: pursuer_spawn"),
        evader_spawn=None if es is None else check_box(es, f"scenario {name}: evader_spawn"),
        space_limit=(
            None
            if (limit is None or unbounded)
            else check_box(limit, f"scenario {name}: space_limit")
        ),
        unbounded=unbounded,
        defaults=dict(defaults),
        description=str(data.get("description", "")),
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
        if path.suffix.lower() == ".toml":
            data = tomllib.loads(raw.decode("utf-8"))
        else:
            data = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"scenario={key!r}: not valid {path.suffix[1:].upper()}: {exc}") from None
    return scenario_from_dict(data, name=path.stem)
