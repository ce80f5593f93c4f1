"""The trial grid: methods x evaders x scenarios x team sizes x seeds, in parallel.

Every method runs on the same seeds (the same initial configurations). Finished trials
are appended to ``trials.csv`` as they complete, so an interrupted run keeps them and
``resume=True`` skips them; the grid's definition is kept in ``grid.json`` so that a
folder holding another grid's results is never silently mixed with this one.
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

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
]
"""``trials.csv`` columns (README, "Results files")."""

KEY = ("method", "evader", "scenario", "n_pursuers", "init", "seed")
"""Columns that identify a trial."""

METHODS: dict[str, tuple[str, dict[str, Any]]] = {
    "becbvc": ("becbvc", {}),
    "becbvc-paper": ("becbvc", {"shrink": "paper"}),
    "becbvc-uniform": ("becbvc", {"density": "uniform"}),
    "becbvc-mpc": ("becbvc-mpc", {}),
    "direct": ("direct", {}),
    "am": ("am", {}),
    "sh": ("sh", {}),
    "oavc": ("oavc", {}),
    "maddpg": ("maddpg", {}),
    "sb3": ("sb3", {}),
}
"""Pursuit methods by name: (agents policy, its parameters). Variants of B-ECBVC:
``-paper`` uses eq. (15) as printed, ``-uniform`` Section III's uniform density,
``-mpc`` the B-spline MPC for double/triple integrators (Section V)."""

EVADERS = ("random", "gp", "mcp", "pfp")
"""Evader policies of the paper."""
INITS = ("any", "encircled", "not_encircled", "mixed")
"""``mixed``: the first half of the seeds encircled, the rest not (Fig. 8a)."""


CHECKPOINTS = Path(__file__).resolve().parents[1] / "checkpoints"
"""Where learned methods find their shipped checkpoints (``<method>/table1-<evader>``);
the environment variable ``PURSUIT_CHECKPOINTS`` points elsewhere."""

CHECKPOINT_FILES = {"maddpg": "maddpg.pt", "sb3": "sb3.zip"}
"""The file a learned method's checkpoint folder must hold."""


def checkpoint_for(method: str, evader: str) -> Path | None:
    """The shipped checkpoint of a learned method against ``evader``, if any."""
    if method not in CHECKPOINT_FILES:
        return None
    root = Path(os.environ.get("PURSUIT_CHECKPOINTS", CHECKPOINTS))
    path = root / method / f"table1-{evader}" / CHECKPOINT_FILES[method]
    return path if path.exists() else None


def available(method: str, evader: str | None = None) -> bool:
    """Whether ``method`` can run here.

    Its policy must exist in this checkout and, for a learned method, a trained
    checkpoint against ``evader`` (with no evader: against any).

    A method that does not is reported as unavailable, never faked.
    """
    from agents import POLICIES

    if METHODS[method][0] not in POLICIES:
        return False
    if method in CHECKPOINT_FILES:
        try:
            import torch  # noqa: F401

            if method == "sb3":
                import stable_baselines3  # noqa: F401
        except ImportError:
            return False
        evaders = [evader] if evader else list(EVADERS)
        return any(checkpoint_for(method, e) is not None for e in evaders)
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
    """Extra keyword arguments of ``pursuit_env.parallel_env`` for every trial."""
    method_kwargs: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Extra policy parameters per method name."""
    evader_kwargs: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Extra policy parameters per evader name."""

    def validate(self) -> None:
        """Raise ValueError naming unknown methods, evaders, scenarios or inits."""
        from pursuit_env.scenarios import BUILTIN

        bad = [m for m in self.methods if m not in METHODS]
        if bad:
            raise ValueError(f"unknown method(s) {bad}; valid: {sorted(METHODS)}")
        bad = [e for e in self.evaders if e not in EVADERS]
        if bad:
            raise ValueError(f"unknown evader(s) {bad}; valid: {list(EVADERS)}")
        bad = [s for s in self.scenarios if s not in BUILTIN and not Path(s).is_file()]
        if bad:
            raise ValueError(
                f"unknown scenario(s) {bad}; valid: {sorted(BUILTIN)} or a .toml/.json file"
            )
        if self.init not in INITS:
            raise ValueError(f"unknown init {self.init!r}; valid: {list(INITS)}")
        if self.trials < 1:
            raise ValueError(f"trials must be >= 1, got {self.trials}")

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
    """One Policy per agent of ``env`` for one trial spec."""
    from agents import make_policy

    name, params = METHODS[spec["method"]]
    params = {**params, **spec["method_kwargs"]}
    ckpt = checkpoint_for(spec["method"], spec["evader"])
    if ckpt is not None and "checkpoint" not in params:
        params["checkpoint"] = str(ckpt)
    return {
        a: make_policy(spec["evader"], **spec["evader_kwargs"])
        if a == "evader_0"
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


def run_trial(spec: dict[str, Any]) -> dict[str, Any]:
    """Run one trial (in a worker process) and return its ``trials.csv`` row."""
    from pursuit_env.metrics import straight_escape_exists

    ep, env = run_episode(spec)
    p = env.params
    start = ep.trajectory["positions"][0]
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
        escapable=int(
            straight_escape_exists(start, p.speed, p.radius, p.capture_radius, p.space_limit)
        ),
        wall_time=ep.wall_time,
    )
    return row


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    return str(v)


def read_trials(path: Path) -> list[dict[str, str]]:
    """Rows of a ``trials.csv`` (strings, as written)."""
    if not path.exists():
        return []
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def row_key(row: dict[str, Any]) -> tuple[str, ...]:
    """The identity of a trial row (all as strings)."""
    return tuple(str(row[k]) for k in KEY)


class GridMismatchError(ValueError):
    """The output folder holds another grid's results."""


def prepare_out(out: Path, grid: Grid, resume: bool, overwrite: bool) -> set[tuple[str, ...]]:
    """Check ``out`` against ``grid``; return the keys of trials already done."""
    out.mkdir(parents=True, exist_ok=True)
    meta = out / "grid.json"
    trials = out / "trials.csv"
    current = json.dumps(asdict(grid), sort_keys=True)
    if overwrite:
        for f in (meta, trials):
            f.unlink(missing_ok=True)
    if meta.exists():
        previous = meta.read_text()
        if json.dumps(json.loads(previous), sort_keys=True) != current:
            raise GridMismatchError(
                f"{out} holds the results of another grid ({meta}); use another --out, "
                "or --overwrite to replace them"
            )
        if not resume and trials.exists() and read_trials(trials):
            raise GridMismatchError(
                f"{out} already holds results of this grid; --resume to continue it, "
                "--overwrite to start again"
            )
    elif trials.exists() and read_trials(trials):
        raise GridMismatchError(f"{trials} exists but {meta} does not; refusing to mix results")
    meta.write_text(json.dumps(asdict(grid), indent=2, sort_keys=True))
    return {row_key(r) for r in read_trials(trials)} if resume else set()


def run_grid(
    grid: Grid,
    out: Path,
    workers: int | None = None,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = True,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, str]]:
    """Run every missing trial of ``grid`` into ``out/trials.csv``; return all rows.

    Trials of unavailable methods are skipped (``unavailable_methods`` lists them).
    Ctrl-C stops the pool; finished trials stay in the file.
    """
    from tqdm import tqdm

    grid.validate()
    done = prepare_out(out, grid, resume, overwrite)
    specs = [
        s for s in grid.specs() if available(s["method"], s["evader"]) and _spec_key(s) not in done
    ]
    path = out / "trials.csv"
    new_file = not path.exists() or path.stat().st_size == 0
    workers = workers or os.cpu_count() or 1
    with path.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        if new_file:
            writer.writeheader()
            f.flush()

        def write(row: dict[str, Any]) -> None:
            writer.writerow({k: _fmt(row[k]) for k in COLUMNS})
            f.flush()
            if on_row is not None:
                on_row(row)

        bar = tqdm(total=len(specs), desc="trials", unit="trial", disable=not progress)
        try:
            if workers <= 1:
                for s in specs:
                    write(run_trial(s))
                    bar.update(1)
            else:
                _parallel(specs, workers, write, bar)
        finally:
            bar.close()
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


def _parallel(
    specs: Iterable[dict[str, Any]], workers: int, write: Callable[[dict[str, Any]], None], bar: Any
) -> None:
    pending: set[Future] = set()
    queue = list(specs)
    ex = ProcessPoolExecutor(max_workers=workers)
    try:
        while queue or pending:
            while queue and len(pending) < 2 * workers:
                pending.add(ex.submit(run_trial, queue.pop(0)))
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                write(fut.result())
                bar.update(1)
    except BaseException:
        for fut in pending:
            fut.cancel()
        ex.shutdown(wait=False, cancel_futures=True)
        raise
    ex.shutdown(wait=True)
    time.sleep(0)
