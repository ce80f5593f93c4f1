"""The trial grid: methods x evaders x scenarios x team sizes x seeds, in parallel.

Every method runs on the same seeds (the same initial configurations). Finished trials
are appended to ``trials.csv`` as they complete, each row as one write of a complete line,
so an interrupted run keeps them (a row cut off by a kill is dropped on resume) and
``resume=True`` skips them; the grid's definition is kept in ``grid.json`` so that a
folder holding another grid's results is never silently mixed with this one. Trials run
in local worker processes or, with ``backend="ray"``, as Ray tasks (``eval.backends``);
either way only the driver writes the files.
"""

from __future__ import annotations

import csv
import functools
import hashlib
import io
import json
import math
import os
import tempfile
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from agents import POLICIES, SHIELD_SUFFIX
from agents.checkpoints import CheckpointError
from agents.identify import TRAINING_FILES, identify, training_file
from agents.shipped import (
    DEFAULT_EVADER,
    REPO_CHECKPOINTS,
    find_checkpoint,
    find_learned_evader,
    is_learned_evader_name,
    learned_evaders,
)
from pursuit_env.files import write_atomic

COLUMNS = [
    "method",
    "evader",
    "scenario",
    "n_pursuers",
    "init",
    "seed",
    "outcome",
    "success",
    "capture_time",
    "encirclement_time",
    "min_obstacle_distance",
    "min_pursuer_distance",
    "collisions",
    "steps",
    "escapable",
    "wall_time",
    "n_evaders",
    "evaders_captured",
    "captured_fraction",
]
"""``trials.csv`` columns, each described in docs/eval.md (the last three also in
docs/multi_evader.md, "Evaluation")."""

LEGACY_COLUMNS = COLUMNS[: COLUMNS.index("n_evaders")]
"""The columns of a ``trials.csv`` written before several evaders: read as one evader,
and rewritten with every column when a run resumes it."""

KEY = ("method", "evader", "scenario", "n_pursuers", "init", "seed")
"""Columns that identify a trial."""

EVADERS = ("random", "gp", "mcp", "pfp")
"""Evader policies of the paper. ``--evaders`` also takes learned evaders by name,
``learned-<pursuer method>`` (``agents.shipped``: ``learned-becbvc`` was trained against
``becbvc``), where they are found (``learned_evaders``)."""

CHECKPOINTS = REPO_CHECKPOINTS
"""The repository's training folders (``<method>/table1-<evader>``), used when present and
``PURSUIT_CHECKPOINTS`` is not set; otherwise the shipped actors (``agents.shipped``)."""

CHECKPOINT_FILES = {method: file for file, method in TRAINING_FILES.items()}
"""The file a learned method's checkpoint folder must hold (``agents.identify``)."""

VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "becbvc-paper": ("becbvc", {"shrink": "paper"}),
    "becbvc-uniform": ("becbvc", {"density": "uniform"}),
    "becbvc-intercept": ("becbvc", {"intercept": math.inf}),
    **{f"{m}{SHIELD_SUFFIX}": (m, {"shield": True}) for m in CHECKPOINT_FILES},
}
"""Variants: ``becbvc-paper`` uses eq. (15) as printed, ``becbvc-uniform`` Section III's
uniform density, ``becbvc-intercept`` centres the density on the evader's predicted
position at the Apollonius interception time, uncapped (docs/controllers.md); ``<m>-shield`` for every learned method ``m`` (each of
``CHECKPOINT_FILES``) runs ``m``'s checkpoint inside the safety shield."""

METHODS: dict[str, tuple[str, dict[str, Any]]] = {
    **{name: (name, {}) for name in sorted(POLICIES) if name not in (*EVADERS, "human")},
    **VARIANTS,
}
"""Pursuit methods by name: (registered policy, its parameters): every registered pursuer
policy (``agents.POLICIES``, from the entry points; ``becbvc-mpc`` is the B-spline MPC
for double/triple integrators, Section V) and the ``VARIANTS``."""

INITS = ("any", "encircled", "not_encircled", "mixed")
"""``mixed``: the first half of the seeds encircled, the rest not (Fig. 8a)."""


def learned_base(method: str) -> str | None:
    """The learned method whose checkpoints ``method`` runs, or None if not learned.

    A learned method runs its own; a variant of one (``maddpg-shield``) its policy's.
    """
    base = METHODS[method][0] if method in METHODS else method
    return base if base in CHECKPOINT_FILES else None


def checkpoint_for(method: str, evader: str) -> Path | None:
    """The checkpoint of a learned method (or its variant) against ``evader``, if any.

    Looked for by ``agents.shipped.find_checkpoint``: in ``$PURSUIT_CHECKPOINTS`` if set,
    else in the repository's ``checkpoints/`` if present (the training file,
    ``CHECKPOINT_FILES``), else among the shipped actor files. Against a learned evader
    (``learned-<m>``) a learned method runs its default checkpoint (the one trained
    against ``agents.shipped.DEFAULT_EVADER``, which ``make_policy`` loads and so the one
    a learned evader trained against ``<m>`` met).
    """
    method = learned_base(method)
    if method is None:
        return None
    if is_learned_evader_name(evader):
        evader = DEFAULT_EVADER
    found = find_checkpoint(method, evader)
    if found is None or not found.is_dir():
        return found
    path = found / CHECKPOINT_FILES[method]
    return path if path.exists() else None


def learned_evader_file(evader: str) -> Path | None:
    """The checkpoint file learned evader ``evader`` runs (None: not learned, or not here).

    ``agents.shipped.find_learned_evader``: the one training file of a training folder
    (``agents.identify.training_file``), else the shipped actor file.
    """
    if not is_learned_evader_name(evader):
        return None
    found = find_learned_evader(evader)
    if found is None or not found.is_dir():
        return found
    try:
        return training_file(found)
    except CheckpointError:  # none, or several: not usable (``available`` reports it)
        return None


def learned_evader_team(evader: str) -> int | None:
    """The team size learned evader ``evader`` was trained against, or None.

    None: not learned, not here, or not recorded. Its observation has one slot per pursuer.
    """
    path = learned_evader_file(evader)
    trained = None if path is None else identify(path).config.get("n_pursuers")
    return None if trained is None else int(trained)


EVADERS_KEY = "evaders"
"""``checkpoints_used``' key of the learned evaders' checkpoints (no method has the name)."""


def checkpoint_lines(used: dict[str, dict[str, dict[str, str]]], digits: int = 64) -> list[str]:
    """``checkpoints_used``' entries as lines, the hash cut to ``digits`` hex digits.

    ``<method> against <evader>: PATH (sha256 H)``, ``learned evader <name>: PATH (sha256 H)``.
    """
    return [
        f"{'learned evader' if m == EVADERS_KEY else m + ' against'} {e}: {c['path']} "
        f"(sha256 {c['sha256'][:digits]})"
        for m, per in used.items()
        for e, c in per.items()
    ]


def checkpoints_used(grid: Grid) -> dict[str, dict[str, dict[str, str]]]:
    """The checkpoint each learned method of ``grid`` runs against each evader.

    ``{method: {evader: {"path": ..., "sha256": ...}}}`` (the file's content hash); only
    learned methods that have one; the learned evaders' under ``EVADERS_KEY``
    (``{"evaders": {name: {"path": ..., "sha256": ...}}}``). Kept in ``grid.json``: a
    resume with other checkpoints is refused, and ``report.md`` and the console name them.
    """
    out: dict[str, dict[str, dict[str, str]]] = {}
    for e in grid.evaders:
        path = learned_evader_file(e)
        if path is not None:
            digest = hashlib.sha256(path.read_bytes()).hexdigest()
            out.setdefault(EVADERS_KEY, {})[e] = {"path": str(path), "sha256": digest}
    for m in grid.methods:
        if learned_base(m) is None:
            continue
        for e in grid.evaders:
            path = checkpoint_for(m, e)
            if path is not None and path.is_file():
                digest = hashlib.sha256(path.read_bytes()).hexdigest()
                out.setdefault(m, {})[e] = {"path": str(path), "sha256": digest}
    return out


def unavailable_cells(grid: Grid) -> list[tuple[str, str]]:
    """The (method, evader) cells of ``grid`` that cannot run here (``available``)."""
    return [(m, e) for m in grid.methods for e in grid.evaders if not available(m, e)]


def available(method: str, evader: str | None = None) -> bool:
    """Whether ``method`` can run here.

    Its policy must exist in this checkout and, for a learned method, torch and a trained
    checkpoint against ``evader`` (with no evader: against any; ``checkpoint_for``), and
    stable-baselines3 for an SB3 training zip (a shipped actor file does not need it).

    A learned evader (``learned-<m>``) must have its checkpoint here too.

    A method that does not is reported as unavailable, never faked.
    """
    if METHODS[method][0] not in POLICIES:
        return False
    if is_learned_evader_name(evader) and learned_evader_file(str(evader)) is None:
        return False
    if learned_base(method) is not None:
        evaders = [evader] if evader else list(EVADERS)
        found = [c for e in evaders if (c := checkpoint_for(method, e)) is not None]
        try:
            import torch  # noqa: F401

            if any(c.suffix == ".zip" for c in found):  # SB3's own zip: read with SB3's net
                import stable_baselines3  # noqa: F401
        except ImportError:
            return False
        return bool(found)
    return True


@dataclass
class Grid:
    """What to run. Lengths in m, times in s."""

    methods: list[str] = field(default_factory=lambda: ["becbvc"])
    evaders: list[str] = field(default_factory=lambda: list(EVADERS))
    scenarios: list[str] = field(default_factory=lambda: ["open"])
    pursuers: list[int | None] = field(default_factory=lambda: [None])
    """Team sizes; None takes the scenario's."""
    trials: int = 10
    seed: int = 0
    init: str = "any"
    env: dict[str, Any] = field(default_factory=dict)
    """Extra keyword arguments of ``pursuit_env.parallel_env`` for every trial (e.g.
    ``n_evaders``: ``pursuit-eval --evaders-count``)."""
    method_kwargs: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Extra policy parameters per method name."""
    evader_kwargs: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Extra policy parameters per evader name."""

    def validate(self) -> None:
        """Raise ValueError naming the first bad field; cheap, and before anything is written.

        Methods, evaders and scenarios must be non-empty lists of known names, each at
        most once (a name given twice is refused, not dropped); team sizes distinct;
        ``trials`` >= 1; ``seed`` an int >= 0. Then every cell's env configuration is
        resolved as the trials will make it (``pursuit_env.config.resolve``: every env
        keyword in range, the scenario file readable and valid, and the robots fitting
        their spawn boxes), so that a bad team size, time limit or scenario file is
        refused here rather than by the first trial.
        """
        from pursuit_env.checks import check_int, check_names, check_seed
        from pursuit_env.config import EnvConfig, resolve
        from pursuit_env.scenarios import BUILTIN

        check_names(self.methods, "methods (--methods)")
        check_names(self.evaders, "evaders (--evaders)")
        check_names(self.scenarios, "scenarios (--scenario)")
        check_names([str(n) for n in self.pursuers], "team sizes (--pursuers)")
        bad = [m for m in self.methods if m not in METHODS]
        if bad:
            raise ValueError(f"unknown method(s) {bad}; valid: {sorted(METHODS)}")
        bad = [e for e in self.evaders if e not in EVADERS and not is_learned_evader_name(e)]
        if bad:
            raise ValueError(
                f"unknown evader(s) {bad}; valid: {list(EVADERS)} or a learned evader "
                f"learned-<method> (here: {learned_evaders()})"
            )
        bad = [s for s in self.scenarios if s not in BUILTIN and not Path(s).is_file()]
        if bad:
            raise ValueError(
                f"unknown scenario(s) {bad}; valid: {sorted(BUILTIN)} or a .toml/.json file"
            )
        if self.init not in INITS:
            raise ValueError(f"unknown init {self.init!r}; valid: {list(INITS)}")
        check_int(self.trials, "trials (--trials)", 1)
        check_seed(self.seed, "seed (--seed)")
        m = self.env.get("n_evaders", 1)
        check_int(m, "n_evaders (--evaders-count)", 1)
        inits = ("encircled", "not_encircled") if self.init == "mixed" else (self.init,)
        if self.init == "mixed" and self.trials < 2:
            inits = ("encircled",)
        for scenario in self.scenarios:
            for n in self.pursuers:
                for init in inits:
                    kw = {"scenario": scenario, "init": init, **self.env}
                    if n is not None:
                        kw["n_pursuers"] = n
                    try:
                        params = resolve(EnvConfig.from_kwargs(**kw))
                    except TypeError as exc:  # an unknown keyword in ``env``
                        raise ValueError(str(exc)) from None
                    self._check_learned_evaders(scenario, params.n_pursuers)

    def _check_learned_evaders(self, scenario: str, n: int) -> None:
        """ValueError naming a learned evader trained for another team size than ``n``."""
        for e in self.evaders:
            trained = learned_evader_team(e)
            if trained is not None and trained != n:
                raise ValueError(
                    f"learned evader {e} was trained against n_pursuers={trained}; "
                    f"scenario {scenario} runs {n} pursuers (--pursuers {trained})"
                )

    def specs(self) -> list[dict[str, Any]]:
        """One dict per trial, in a fixed order."""
        out = []
        for scenario in self.scenarios:
            for n in self.pursuers:
                for evader in self.evaders:
                    for method in self.methods:
                        for k in range(self.trials):
                            init = self.init
                            if init == "mixed":
                                init = "encircled" if k < self.trials / 2 else "not_encircled"
                            out.append(
                                {
                                    "method": method,
                                    "evader": evader,
                                    "scenario": scenario,
                                    "n_pursuers": n,
                                    "init": init,
                                    "seed": self.seed + k,
                                    "env": dict(self.env),
                                    "method_kwargs": dict(self.method_kwargs.get(method, {})),
                                    "evader_kwargs": dict(self.evader_kwargs.get(evader, {})),
                                }
                            )
        return out


def make_env(spec: dict[str, Any], **extra: Any) -> Any:
    """The env of one trial spec."""
    import pursuit_env

    kw = {"scenario": spec["scenario"], "init": spec["init"], **spec["env"], **extra}
    if spec["n_pursuers"] is not None:
        kw["n_pursuers"] = spec["n_pursuers"]
    return pursuit_env.parallel_env(**kw)


def make_policies(spec: dict[str, Any], env: Any) -> dict[str, Any]:
    """One Policy per agent of ``env`` for one trial spec.

    The evader policy for each evader agent, the method for each pursuer.
    """
    from agents import make_learned_evader, make_policy

    name, params = METHODS[spec["method"]]
    params = {**params, **spec["method_kwargs"]}
    ckpt = checkpoint_for(spec["method"], spec["evader"])
    if ckpt is not None and "checkpoint" not in params:
        params["checkpoint"] = str(ckpt)
    evader = spec["evader"]
    if is_learned_evader_name(evader):  # the file grid.json hashed; None: it says where it looked
        make_evader = functools.partial(
            make_learned_evader, evader, checkpoint=learned_evader_file(evader)
        )
    else:
        make_evader = functools.partial(make_policy, evader)
    return {
        a: make_evader(**spec["evader_kwargs"])
        if a.startswith("evader_")
        else make_policy(name, **params)
        for a in env.possible_agents
    }


def run_episode(spec: dict[str, Any], trace: bool = False) -> tuple[Any, Any]:
    """Run one trial spec; returns (Episode, env)."""
    from eval.rollout import rollout

    env = make_env(spec)
    policies = make_policies(spec, env)
    if not trace:
        for p in policies.values():
            if hasattr(p, "record_trace"):
                p.record_trace = False
    return rollout(env, policies, seed=spec["seed"]), env


RECORDING = "_recording"
"""The key of a row (not a column) carrying the trial's recording from a worker to the
driver (``eval.record``), when the spec has ``record`` set."""


def run_trial(spec: dict[str, Any]) -> dict[str, Any]:
    """Run one trial (in a worker process) and return its ``trials.csv`` row.

    With ``spec["record"]`` true the row also carries the trial's recording (the bytes
    of its ``.npz``) under ``RECORDING``.
    """
    from pursuit_env.metrics import escapable

    ep, env = run_episode(spec)
    p = env.params
    start = ep.trajectory["positions"][0]
    starts_escapable = escapable(p, start)  # some evader can run straight out
    row = {k: spec[k] for k in KEY}
    row["n_pursuers"] = p.n_pursuers
    row.update(
        outcome=ep.outcome,
        success=int(ep.success),
        capture_time=ep.capture_time,
        encirclement_time=ep.encirclement_time,
        min_obstacle_distance=ep.min_obstacle_distance,
        min_pursuer_distance=ep.min_pursuer_distance,
        collisions=ep.collisions,
        steps=ep.steps,
        escapable=int(starts_escapable),
        wall_time=ep.wall_time,
        n_evaders=ep.n_evaders,
        evaders_captured=ep.evaders_captured,
        captured_fraction=ep.captured_fraction,
    )
    if spec.get("record"):  # the driver writes it to RECORD_DIR before the row
        from eval.record import encode

        row[RECORDING] = encode(ep, env, row)
    return row


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    return str(v)


class GridMismatchError(ValueError):
    """The output folder holds another grid's results."""


class OutputError(ValueError):
    """The output folder cannot be used (a file, not creatable, not writable, corrupt)."""


class TrialsFileError(ValueError):
    """A ``trials.csv`` that cannot be continued; the message names the file and line."""


_INT_COLUMNS = (
    "n_pursuers",
    "seed",
    "success",
    "collisions",
    "steps",
    "escapable",
    "n_evaders",
    "evaders_captured",
)
_FLOAT_COLUMNS = (
    "capture_time",
    "encirclement_time",
    "min_obstacle_distance",
    "min_pursuer_distance",
    "wall_time",
    "captured_fraction",
)
_FLAG_COLUMNS = ("success", "escapable")


def _check_row(values: list[str], where: str, columns: list[str] = COLUMNS) -> dict[str, str]:
    """The row of ``values`` as a dict, or TrialsFileError naming ``where`` and the field.

    A row of a legacy file (``columns`` = ``LEGACY_COLUMNS``) is completed as one evader.
    """
    if len(values) != len(columns):
        raise TrialsFileError(
            f"{where}: {len(values)} fields, expected {len(columns)} ({','.join(columns)})"
        )
    row = dict(zip(columns, values, strict=True))
    if columns is LEGACY_COLUMNS:
        caught = int(row["outcome"] == "captured")
        row.update(
            n_evaders="1", evaders_captured=str(caught), captured_fraction=_fmt(float(caught))
        )
    for k in _INT_COLUMNS:
        try:
            int(row[k])
        except ValueError:
            raise TrialsFileError(f"{where}: {k} must be an integer, got {row[k]!r}") from None
    for k in _FLAG_COLUMNS:
        if row[k] not in ("0", "1"):
            raise TrialsFileError(f"{where}: {k} must be 0 or 1, got {row[k]!r}")
    for k in _FLOAT_COLUMNS:
        try:
            float(row[k])
        except ValueError:
            raise TrialsFileError(f"{where}: {k} must be a number, got {row[k]!r}") from None
    for k in ("method", "evader", "scenario", "init", "outcome"):
        if not row[k]:
            raise TrialsFileError(f"{where}: {k} is empty")
    _check_consistent(row, where)
    return row


_ENDINGS = ("captured", "escaped", "timeout", "collided")
"""The outcomes a finished trial can have (``pursuit_env.Outcome`` labels, not running)."""


def _check_consistent(row: dict[str, str], where: str) -> None:
    """TrialsFileError naming ``where`` and the fields when a row contradicts itself.

    What ``run_trial`` writes always holds: the outcome is one of ``_ENDINGS``; success is
    1 exactly when the outcome is captured with 0 collisions; capture_time is a time
    (>= 0) exactly when captured, else nan; counts are >= 0 and n_pursuers, n_evaders
    >= 1; 0 <= evaders_captured <= n_evaders, all of them when captured, and
    captured_fraction = evaders_captured / n_evaders.
    """

    def bad(fields: str, why: str) -> TrialsFileError:
        shown = ", ".join(
            f"{k}={row[k]}" if row[k].isprintable() else f"{k}={row[k]!r}" for k in fields.split()
        )
        return TrialsFileError(f"{where}: {shown}: {why}; the row contradicts itself")

    if row["outcome"] not in _ENDINGS:
        raise bad("outcome", f"not a finished trial's outcome {list(_ENDINGS)}")
    for k in ("seed", "collisions", "steps", "evaders_captured"):
        if int(row[k]) < 0:
            raise bad(k, "must be >= 0")
    for k in ("n_pursuers", "n_evaders"):
        if int(row[k]) < 1:
            raise bad(k, "must be >= 1")
    won = row["outcome"] == "captured" and int(row["collisions"]) == 0
    if int(row["success"]) != won:
        raise bad(
            "success outcome collisions", "success is 1 exactly when captured with 0 collisions"
        )
    t = float(row["capture_time"])
    if (row["outcome"] == "captured") != (t >= 0):  # nan compares false
        raise bad("capture_time outcome", "a capture time (>= 0) exactly when captured, else nan")
    m, caught = int(row["n_evaders"]), int(row["evaders_captured"])
    if caught > m or (row["outcome"] == "captured" and caught != m):
        raise bad("evaders_captured n_evaders outcome", "at most n_evaders, all when captured")
    if not math.isclose(float(row["captured_fraction"]), caught / m, rel_tol=1e-9, abs_tol=1e-12):
        raise bad(
            "captured_fraction evaders_captured n_evaders", "must be evaders_captured / n_evaders"
        )
    if not float(row["wall_time"]) >= 0:
        raise bad("wall_time", "must be a duration >= 0 s")


def read_trials(
    path: Path, grid_keys: set[tuple[str, ...]] | None = None, whole_lines: bool = False
) -> list[dict[str, str]]:
    """Rows of a ``trials.csv`` (strings, as written), checked; the file is only read.

    The file must be UTF-8 CSV, the header ``COLUMNS``, every row complete with
    parseable numbers that agree with each other (``_check_consistent``), and no trial
    twice; with ``grid_keys``, every row's trial must be one of them. ``whole_lines``:
    a last line without its newline (an interrupted write) is left out.

    Raises:
        TrialsFileError: naming the file (not a file, not UTF-8, not CSV), or the file
            and line of the first bad row and its fields.
    """
    if not path.exists():
        return []
    if not path.is_file():
        raise TrialsFileError(f"{path} is not a file (a folder?); remove it, or use another --out")
    try:
        data = path.read_bytes()
        if whole_lines and not data.endswith(b"\n"):
            data = data[: data.rfind(b"\n") + 1]
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise TrialsFileError(
            f"{path}: not a trials.csv (not UTF-8 text: byte {exc.start} is {exc.object[exc.start]:#04x}); "
            "use another --out, or --overwrite to start again"
        ) from None
    except OSError as exc:
        raise TrialsFileError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    return _read_rows(path, text, grid_keys)


def _clip(text: str, most: int = 120) -> str:
    """``repr(text)``, cut to ``most`` characters (a message stays one short line)."""
    r = repr(text)
    return r if len(r) <= most else r[: most - 3] + "..."


def _read_rows(
    path: Path, text: str, grid_keys: set[tuple[str, ...]] | None
) -> list[dict[str, str]]:
    """The checked rows of ``text``, the content of the ``trials.csv`` at ``path``."""
    rows: list[dict[str, str]] = []
    seen: dict[tuple[str, ...], int] = {}
    with io.StringIO(text, newline="") as f:
        reader = csv.reader(f)
        try:
            header = next(reader, None)
        except csv.Error as exc:
            raise TrialsFileError(f"{path}:1: not CSV ({exc})") from None
        if header is None:
            return []
        columns = LEGACY_COLUMNS if header == LEGACY_COLUMNS else COLUMNS
        if header != columns:
            raise TrialsFileError(
                f"{path}:1: header {_clip(','.join(header))} is not {','.join(COLUMNS)!r}; "
                "this file was not written by this version of pursuit-eval"
            )
        while True:
            try:
                values = next(reader, None)
            except csv.Error as exc:
                raise TrialsFileError(f"{path}:{reader.line_num}: not CSV ({exc})") from None
            if values is None:
                break
            where = f"{path}:{reader.line_num}"
            row = _check_row(values, where, columns)
            key = row_key(row)
            if key in seen:
                raise TrialsFileError(
                    f"{where}: trial {key} is already on line {seen[key]}; "
                    "remove one of them or start again with --overwrite"
                )
            if grid_keys is not None and key not in grid_keys:
                raise TrialsFileError(
                    f"{where}: trial {key} is not one of this grid's trials; "
                    "use another --out, or --overwrite to start again"
                )
            seen[key] = reader.line_num
            rows.append(row)
    return rows


def read_trials_lenient(path: Path) -> tuple[list[dict[str, str]], int]:
    """The readable rows of a ``trials.csv`` and the number of lines skipped.

    For showing what a damaged file still holds (``report.html``): a row cut mid-line,
    a bad field or a repeated trial is skipped instead of raising; a missing file or a
    header of another format gives no rows.
    """
    if not path.is_file():
        return [], 0
    rows: list[dict[str, str]] = []
    seen: set[tuple[str, ...]] = set()
    skipped = 0
    with path.open(newline="", errors="replace") as f:
        reader = csv.reader(f)
        try:
            header = next(reader, None)
        except csv.Error:
            return [], 0
        if header not in (COLUMNS, LEGACY_COLUMNS):
            return [], 0
        columns = LEGACY_COLUMNS if header == LEGACY_COLUMNS else COLUMNS
        while True:
            try:
                values = next(reader)
            except StopIteration:
                break
            except csv.Error:
                skipped += 1
                continue
            try:
                row = _check_row(values, f"{path}:{reader.line_num}", columns)
            except TrialsFileError:
                skipped += 1
                continue
            key = row_key(row)
            if key in seen:
                skipped += 1
                continue
            seen.add(key)
            rows.append(row)
    return rows, skipped


def drop_partial_line(path: Path) -> int:
    """Cut a last line that has no newline (a write that was interrupted) off ``path``.

    Every row is written whole with one write of a complete line, so only a kill or a
    crash in the middle of it leaves a line without its newline. Warns when it cuts.

    Returns:
        The number of bytes dropped (0 when the file ends with a newline or is absent).
    """
    if not path.is_file():
        return 0
    data = path.read_bytes()
    if not data or data.endswith(b"\n"):
        return 0
    keep = data.rfind(b"\n") + 1
    with path.open("r+b") as f:
        f.truncate(keep)
        f.flush()
        os.fsync(f.fileno())
    dropped = len(data) - keep
    warnings.warn(
        f"{path}: dropped a partial last line ({dropped} bytes, an interrupted write); "
        "that trial runs again",
        stacklevel=2,
    )
    return dropped


class TrialsWriter:
    """Appends rows to ``trials.csv``, each as one write of a complete line, then fsync.

    A kill can only leave a last line without its newline, which ``drop_partial_line``
    (called on open) removes.
    """

    def __init__(self, path: Path) -> None:
        drop_partial_line(path)
        self.path = path
        self._fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        if os.fstat(self._fd).st_size == 0:
            self._write_line(COLUMNS)

    def _write_line(self, values: list[str]) -> None:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(values)
        data = buf.getvalue().encode()
        while data:
            n = os.write(self._fd, data)
            data = data[n:]
        os.fsync(self._fd)

    def write(self, row: dict[str, Any]) -> None:
        """Append one ``trials.csv`` row (a dict with every column)."""
        self._write_line([_fmt(row[k]) for k in COLUMNS])

    def close(self) -> None:
        """Close the file."""
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


def row_key(row: dict[str, Any]) -> tuple[str, ...]:
    """The identity of a trial row (all as strings)."""
    return tuple(str(row[k]) for k in KEY)


def _check_out(out: Path) -> None:
    """Create ``out`` if needed; OutputError with one clear sentence if it is unusable."""
    if out.exists() and not out.is_dir():
        raise OutputError(f"--out {out} is a file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create the output folder {out}: {exc.strerror}") from None
    try:
        fd, probe = tempfile.mkstemp(dir=out, prefix=".write-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputError(f"cannot write into the output folder {out}: {exc.strerror}") from None


def _clear_recordings(out: Path) -> None:
    """Remove the recordings (and interrupted temporaries) of ``out``'s previous run."""
    from eval.record import RECORD_DIR

    rec = out / RECORD_DIR
    if rec.is_dir():
        for f in rec.iterdir():
            if f.is_file() and f.name.endswith((".npz", ".tmp")):
                f.unlink()


def _header(path: Path) -> list[str] | None:
    """The first row of a CSV file (None when empty)."""
    with path.open(newline="") as f:
        return next(csv.reader(f), None)


def _has_rows(path: Path) -> bool:
    """Whether ``path`` holds anything past its header line."""
    if not path.is_file():
        return False
    with path.open("rb") as f:
        f.readline()
        return bool(f.read(1))


def _definition(grid: Grid) -> dict[str, Any]:
    """What ``grid.json`` holds: the grid and, with learned methods, their checkpoints."""
    meta: dict[str, Any] = asdict(grid)
    ckpts = checkpoints_used(grid)
    if ckpts:
        meta["checkpoints"] = ckpts
    return meta


def prepare_out(out: Path, grid: Grid, resume: bool, overwrite: bool) -> set[tuple[str, ...]]:
    """Check ``out`` against ``grid``; return the keys of trials already done.

    Raises:
        OutputError: ``out`` is a file, cannot be created or written, or holds a
            ``grid.json`` that is not JSON.
        GridMismatchError: ``out`` holds another grid's results, or this grid's without
            ``resume``.
        TrialsFileError: with ``resume``, a bad row of ``trials.csv`` (file and line named).
    """
    _check_out(out)
    meta = out / "grid.json"
    trials = out / "trials.csv"
    for f in (meta, trials):
        if f.exists() and not f.is_file():
            raise OutputError(f"{f} is not a file (a folder?); remove it, or use another --out")
    definition = _definition(grid)
    current = json.dumps(definition, sort_keys=True)
    if overwrite:
        for f in (meta, trials):
            f.unlink(missing_ok=True)
        _clear_recordings(out)
    if meta.exists():
        try:
            previous = json.loads(meta.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise OutputError(
                f"{meta} is not a readable grid definition ({exc}); "
                "use another --out, or --overwrite to replace it"
            ) from None
        if (
            isinstance(previous, dict)
            and json.dumps(
                {k: v for k, v in previous.items() if k != "checkpoints"}, sort_keys=True
            )
            == json.dumps(asdict(grid), sort_keys=True)
            and previous.get("checkpoints") != definition.get("checkpoints")
        ):
            raise GridMismatchError(
                f"{out} holds results of this grid run with other checkpoints ({meta}: "
                "checkpoints); use another --out, or --overwrite to start again"
            )
        if json.dumps(previous, sort_keys=True) != current:
            raise GridMismatchError(
                f"{out} holds the results of another grid ({meta}); use another --out, "
                "or --overwrite to replace them"
            )
        if not resume and _has_rows(trials):
            raise GridMismatchError(
                f"{out} already holds results of this grid; --resume to continue it, "
                "--overwrite to start again"
            )
    elif _has_rows(trials):
        raise GridMismatchError(f"{trials} exists but {meta} does not; refusing to mix results")
    if not resume:
        trials.unlink(missing_ok=True)  # at most a header: it starts afresh
        _clear_recordings(out)
    done: set[tuple[str, ...]] = set()
    if resume:
        keys = {_spec_key(s) for s in grid.specs()}
        rows = read_trials(trials, keys, whole_lines=True)  # refused: the file is untouched
        drop_partial_line(trials)
        done = {row_key(r) for r in rows}
        if rows and _header(trials) == LEGACY_COLUMNS:  # every column from now on
            buf = io.StringIO()
            w = csv.writer(buf, lineterminator="\n")
            w.writerow(COLUMNS)
            w.writerows([r[k] for k in COLUMNS] for r in rows)
            write_atomic(trials, buf.getvalue())
    write_atomic(meta, json.dumps(definition, indent=2, sort_keys=True))
    return done


BACKENDS = ("process", "ray")
"""Where trials run: ``process``, a pool of local worker processes; ``ray``, Ray tasks."""


def run_grid(
    grid: Grid,
    out: Path,
    workers: int | None = None,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = True,
    on_row: Callable[[dict[str, Any]], None] | None = None,
    backend: str = "process",
    address: str | None = None,
    batch: int | None = None,
    record: bool = True,
) -> list[dict[str, str]]:
    """Run every missing trial of ``grid`` into ``out/trials.csv``; return all rows.

    With ``record`` each trial's recording goes to ``out/recordings/`` (``eval.record``),
    written whole before its row.

    Trials of unavailable methods are skipped (``unavailable_methods`` lists them).
    Only this process writes ``trials.csv``, a row as each trial finishes; Ctrl-C
    stops the workers and keeps the finished trials in the file.

    Args:
        grid: What to run.
        out: The output folder.
        workers: ``process``: worker processes (default: all cores; 1 runs in this
            process). ``ray`` started here: its CPUs (default: all cores).
        resume: Skip the trials already in ``out/trials.csv``.
        overwrite: Delete the results in ``out`` first.
        progress: Show a progress bar of finished trials.
        on_row: Called with each new row after it is written.
        backend: One of ``BACKENDS``.
        address: ``ray``: the cluster to join (``ray start --head`` prints it); None
            starts a local Ray.
        batch: ``ray``: trials per task (default: chosen from the grid and the CPUs).
        record: Keep every trial's recording (``pursuit-eval --no-record``: False).

    Raises:
        ValueError: an unknown backend; see ``prepare_out`` for the output folder's.
        ImportError: ``ray`` without Ray installed (the message says how to install it).
    """
    from tqdm import tqdm

    from eval import backends
    from eval.record import RECORD_DIR, record_name

    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; valid: {list(BACKENDS)}")
    if backend == "ray":
        backends.require_ray()
    grid.validate()
    done = prepare_out(out, grid, resume, overwrite)
    specs = [
        {**s, "record": record}
        for s in grid.specs()
        if available(s["method"], s["evader"]) and _spec_key(s) not in done
    ]
    path = out / "trials.csv"
    rec_dir = out / RECORD_DIR
    if record:
        rec_dir.mkdir(exist_ok=True)
    writer = TrialsWriter(path)
    try:

        def write(row: dict[str, Any]) -> None:
            data = row.pop(RECORDING, None)
            if data is not None:  # the recording first: a row always has its file
                write_atomic(rec_dir / record_name(row), data)
            writer.write(row)
            if on_row is not None:
                on_row(row)

        bar = tqdm(total=len(specs), desc="trials", unit="trial", disable=not progress)
        try:
            if backend == "ray":
                backends.run_ray(
                    run_trial, specs, write, bar.update, address=address, cpus=workers,
                    batch=batch, key=row_key,
                )  # fmt: skip
            else:
                backends.run_process(
                    run_trial, specs, write, bar.update, workers or os.cpu_count() or 1
                )
        finally:
            bar.close()
    finally:
        writer.close()
    return read_trials(path)


def _spec_key(spec: dict[str, Any]) -> tuple[str, ...]:
    """The key of a spec as it will appear in the file (team size resolved)."""
    row = {k: spec[k] for k in KEY}
    if row["n_pursuers"] is None:
        row["n_pursuers"] = _default_n(spec)
    return row_key(row)


def _default_n(spec: dict[str, Any]) -> int:
    from pursuit_env.config import PAPER_DEFAULTS
    from pursuit_env.scenarios import load_scenario

    return int(
        load_scenario(spec["scenario"]).defaults.get("n_pursuers", PAPER_DEFAULTS["n_pursuers"])
    )
