"""A run's record fed back in: ``pursuit-train --config FILE`` and the ``COMMAND`` file.

``config.json`` (written into every run's output folder) holds every setting of the run
beside values the trainer derived (observation size, scales, the step reached).
``config_algo`` and ``config_values`` read it back as data only (``json.loads``, never
code) and check it: the algorithm it names, each key a flag of that algorithm (or one
of the values the trainer records, which are ignored), each value of its flag's type.
Every failure is a ValueError of one line naming the file, the key and the value.

``command_line`` is the shell command that reproduces a run: ``pursuit-train --algo A``
and every flag of the algorithm with the run's value, shell-quoted; ``write_command``
writes it to ``OUT/COMMAND`` atomically.
"""

from __future__ import annotations

import dataclasses
import json
import shlex
from pathlib import Path
from typing import Any

from pursuit_env.files import write_atomic

ALGO_NAMES = {"maddpg": "maddpg", "sb3": "sb3", "ppo": "sb3", "mappo": "mappo"}
"""The ``algo`` a ``config.json`` records -> its ``pursuit-train --algo``: PS-PPO's
``config.json`` says ``"ppo"``, its flag is ``--algo sb3``."""

FORMAT_ALGOS = {"pursuit-sb3-1": "sb3"}
"""A ``config.json``'s ``format`` tag -> its ``--algo`` (for files that record no ``algo``)."""

DEFAULT_ALGO = "maddpg"
"""The algorithm of a ``config.json`` that names none (MADDPG's before it recorded it),
as ``pursuit-train`` without ``--algo`` trains MADDPG."""

RECORDED = {
    "maddpg": ("algo", "obs_dim", "n_pursuers", "step", "features"),
    "sb3": ("format", "algo", "obs_dim", "n_pursuers", "obs_scale", "step", "num_timesteps"),
    "mappo": (
        "algo",
        "obs_dim",
        "state_dim",
        "n_pursuers",
        "obs_scale",
        "state_scale",
        "features",
        "step",
    ),
}
"""Keys each trainer writes into ``config.json`` that are no flag but values it derived
(sizes, scales, the step reached): ``--config`` accepts and ignores them."""


RETIRED = {"mappo": {"vec_backend": "fast"}}
"""Settings older runs recorded that are no longer flags, with the one value that is
today's behaviour (MAPPO's ``vec_backend``: the batched env is now its only backend):
``--config`` accepts them at that value and refuses any other."""


def flag_value(argv: list[str], flag: str) -> str | None:
    """The value of ``flag VALUE`` (or ``flag=VALUE``) in ``argv``, else None.

    The last one counts, as argparse's would.
    """
    value = None
    for i, x in enumerate(argv):
        if x == flag and i + 1 < len(argv):
            value = argv[i + 1]
        elif x.startswith(flag + "="):
            value = x.split("=", 1)[1]
    return value


def config_flag(argv: list[str]) -> str | None:
    """The value of ``--config FILE`` (or ``--config=FILE``) in ``argv``, else None."""
    return flag_value(argv, "--config")


def read_config(path: str | Path) -> dict[str, Any]:
    """The JSON object in ``path`` (parsed as data, never evaluated).

    Raises:
        ValueError: one line naming ``path`` when it is missing, unreadable, not JSON
            (NaN and Infinity included: JSON has no such numbers) or not an object.
    """
    p = Path(path)

    def no_constant(name: str) -> Any:
        raise ValueError(f"{name} is not a JSON number")

    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ValueError(f"--config {p}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise ValueError(f"--config {p}: cannot be read ({reason})") from None
    try:
        data = json.loads(text, parse_constant=no_constant)
    except (ValueError, RecursionError) as exc:
        raise ValueError(f"--config {p}: not JSON ({' '.join(str(exc).split())})") from None
    if not isinstance(data, dict):
        raise ValueError(
            f"--config {p}: not a JSON object of settings (got a {type(data).__name__})"
        )
    return data


def config_algo(data: dict[str, Any], path: str | Path, given: str | None = None) -> str:
    """The ``--algo`` of a run's config ``data`` (read from ``path``).

    Its ``algo`` key (``"ppo"`` is ``sb3``), else its ``format`` tag, else ``given`` (the
    ``--algo`` beside ``--config``), else ``DEFAULT_ALGO``.

    Raises:
        ValueError: naming ``path`` when the recorded algorithm is unknown or differs
            from ``given``.
    """
    recorded = data.get("algo")
    if recorded is None and data.get("format") in FORMAT_ALGOS:
        recorded = FORMAT_ALGOS[data["format"]]
    if recorded is None:
        return given or DEFAULT_ALGO
    if not isinstance(recorded, str) or recorded not in ALGO_NAMES:
        raise ValueError(
            f"--config {path}: algo={recorded!r} is not one of {sorted(set(ALGO_NAMES.values()))}"
        )
    algo = ALGO_NAMES[recorded]
    if given is not None and given != algo:
        raise ValueError(f"--config {path} records a {algo} run; --algo {given} contradicts it")
    return algo


def _type_name(value: Any) -> str:
    return "null" if value is None else type(value).__name__


def check_value(value: Any, default: Any, key: str, path: str | Path) -> Any:
    """``value`` for the flag whose default is ``default``, in the flag's type.

    A bool flag takes true or false; an int flag an integer (not a bool, not ``3.0``); a
    float flag any number (not a bool), returned as a float; a str flag a string; ``seed``
    an integer >= 0.

    Raises:
        ValueError: naming ``path``, ``key``, the value and the type wanted.
    """
    where = f"--config {path}: {key}={value!r}"
    if key == "seed":
        if value is None or isinstance(value, bool) or not isinstance(value, int) or value < 0:
            _bad(where, "an integer >= 0")
        return value
    if isinstance(default, bool):
        if not isinstance(value, bool):
            _bad(where, "true or false")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            _bad(where, "an integer")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            _bad(where, "a number")
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            _bad(where, "a string")
        return value
    raise ValueError(f"--config {path}: {key} has no flag type")  # not reached: fields are plain


def _bad(where: str, want: str) -> Any:
    raise ValueError(f"{where} must be {want}")


def config_values(
    data: dict[str, Any], path: str | Path, algo: str, cls: Any, fields: tuple[str, ...]
) -> dict[str, Any]:
    """The settings of a run's config ``data`` as ``cls``'s field values, each checked.

    ``fields`` are the flags of ``--algo algo``; ``extra`` (env keywords of the Python
    API) must be an object with string keys; the keys in ``RECORDED[algo]`` are ignored;
    a field of ``cls`` that is no flag of this algorithm is accepted only at its default
    (PS-PPO's and MAPPO's ``config.json`` record the MADDPG-only ``hard_starts`` too), a
    retired setting (``RETIRED``) only at today's behaviour.
    MADDPG records its ``obs_scale`` flag as the scale itself (a list) or null.

    Raises:
        ValueError: naming ``path`` and the first key that is no flag of ``algo`` or has
            a value of the wrong type.
    """
    defaults = cls()
    names = {f.name for f in dataclasses.fields(cls)}
    out: dict[str, Any] = {}
    for key, value in data.items():
        if key in RECORDED.get(algo, ()):
            continue
        if algo == "maddpg" and key == "obs_scale" and (value is None or isinstance(value, list)):
            out[key] = value is not None  # the scale used, or None: obs_scale was off
            continue
        if key == "extra":
            if not isinstance(value, dict):
                _bad(f"--config {path}: extra={value!r}", "an object of env keywords")
            out[key] = dict(value)
            continue
        if key in fields:
            out[key] = check_value(value, getattr(defaults, key), key, path)
            continue
        retired = RETIRED.get(algo, {})
        if key in retired:
            if value != retired[key]:
                raise ValueError(
                    f"--config {path}: {key}={value!r} is no longer available "
                    f"({key} is now always {retired[key]!r})"
                )
            continue
        if key in names and value == getattr(defaults, key):
            continue  # a setting this trainer does not use, at its default
        raise ValueError(
            f"--config {path}: {key!r} is not a flag of pursuit-train --algo {algo} "
            f"(value {value!r})"
        )
    return out


def command_line(algo: str, args: Any, fields: tuple[str, ...], more: tuple[str, ...] = ()) -> str:
    """The ``pursuit-train`` command that reproduces a run of ``args``, shell-quoted.

    ``--algo algo`` and every flag in ``fields`` with its value in ``args`` (bools as
    ``--x`` / ``--no-x``, floats as their shortest exact ``repr``), so later changes of the
    defaults do not change what it runs, then the words ``more`` (``--seeds 0,1,2``).
    ``--resume`` and ``--quiet`` are left out.
    """
    parts = ["pursuit-train", "--algo", algo]
    for f in fields:
        v = getattr(args, f)
        name = f"--{f.replace('_', '-')}"
        if isinstance(v, bool):
            parts.append(name if v else f"--no-{f.replace('_', '-')}")
        else:
            parts += [name, repr(v) if isinstance(v, float) else str(v)]
    return shlex.join([*parts, *more])


def write_command(
    out: str | Path, algo: str, args: Any, fields: tuple[str, ...], more: tuple[str, ...] = ()
) -> Path:
    """Write ``out/COMMAND`` (``command_line`` and a newline) atomically; returns its path.

    A run given env keywords through the Python API (``args.extra``), which no flag
    carries, gets a second line, a shell comment naming them: the command alone does not
    reproduce that run.
    """
    text = command_line(algo, args, fields, more) + "\n"
    extra = getattr(args, "extra", None)
    if extra:
        text += f"# not on the command line: env keywords of the Python API, extra={extra!r}\n"
    path = Path(out) / "COMMAND"
    write_atomic(path, text)
    return path


__all__ = [
    "ALGO_NAMES",
    "DEFAULT_ALGO",
    "RECORDED",
    "RETIRED",
    "check_value",
    "command_line",
    "config_algo",
    "config_flag",
    "config_values",
    "flag_value",
    "read_config",
    "write_command",
]
