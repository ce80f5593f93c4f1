"""What both learned baselines share.

The training env's settings, the env itself, the observation scale, the periodic
evaluation, the learning curve and the ``pursuit-train`` flag parsing (``run_trainer``).
"""

from __future__ import annotations

import argparse
import ast
import csv
import dataclasses
import inspect
import sys
import textwrap
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import pursuit_env
from agents.networks import observation_scale
from pursuit_env.checks import CliParser, check_int, check_seed, flag
from pursuit_env.config import EnvConfig, resolve
from pursuit_env.outcome import Outcome, is_success
from training.rerun import config_algo, config_flag, config_values, read_config, write_command


@dataclass
class EnvArgs:
    """The training env and bookkeeping settings (each is a ``pursuit-train`` flag)."""

    scenario: str = "two_obstacles"
    """Scenario: a built-in name or a .toml/.json file."""
    pursuers: int = 3
    """Number of pursuers n, a count."""
    evader: str = "random"
    """Scripted evader policy (a registered policy name)."""
    steps: int = 300_000
    """Joint environment steps to train for [steps]."""
    seed: int = 0
    """Seed of everything (an integer >= 0)."""
    out: str = "runs/learned"
    """Output folder (checkpoint, config.json, COMMAND, curve)."""
    max_time: float = 120.0
    """Episode limit [s] during training."""
    reward_own_progress: float = 1.0
    """The env's individual shaping: reward per metre a pursuer closes on the evader."""
    reward_collision: float = 5.0
    """The env's penalty per contact a pursuer begins [reward per contact]."""
    reward_clearance: float = 0.0
    """The env's penalty per env step [reward per step] for closing within
    ``clearance_margin`` of an obstacle or a teammate."""
    clearance_margin: float = 0.5
    """The gap [m] below which ``reward_clearance`` starts to apply."""
    reward_encirclement: float = 0.0
    """The env's shared reward per metre that max(d_e, 0) decreases (closing the hull)."""
    reward_exit: float = 0.0
    """The env's shared reward per metre the evader's distance to the space limit's edge
    grows; a learning evader (``--role evader``) gets minus it: per metre it heads out."""
    end_on_contact: bool = True
    """End a training episode at a pursuer's first contact (env ``end_on_contact``): a
    success needs zero contacts, and sliding along a wall is otherwise cheap."""
    obstacle_length: float = 1.0
    """Length [m] the offsets to the nearest obstacle points are divided by."""
    body_margin: float = 0.0
    """Extra radius [m] the pursuers' bodies have in the training env (not in
    evaluation): contacts end training episodes that far out, so the learned pursuers
    keep that much more clearance from walls and teammates than they need."""
    train_init: str = "any"
    """Start rule of the training episodes (env ``init``: ``any``, ``encircled``,
    ``not_encircled``, ``escapable``; a curriculum, e.g. ``escapable`` for a learned evader
    to meet the starts it can win). Evaluation episodes always start ``any``."""
    hard_starts: float = 0.0
    """Share of training episodes (0 to 1) that start hard (``hard_start``): one pursuer placed
    just clear of an obstacle or of a teammate. Evaluation starts are never changed."""
    hard_gap: float = 1.0
    """Largest gap [m] between bodies in a hard start."""
    eval_every: int = 25_000
    """Joint env steps between periodic evaluations [steps] (0: none)."""
    eval_episodes: int = 10
    """Episodes per periodic evaluation (seeds 10000, 10001, ...) [episodes]."""
    extra: dict[str, Any] = field(default_factory=dict)
    """Extra env keyword arguments."""


MADDPG_ENV_FIELDS = ("hard_starts", "hard_gap")
"""EnvArgs fields only the MADDPG trainer uses (its own reset loop)."""


def cli_fields(cls: Any, exclude: tuple[str, ...] = ()) -> tuple[str, ...]:
    """Every field of the trainer's settings dataclass ``cls``, as ``pursuit-train`` flags.

    ``extra`` (a dict of env keywords) is the Python API's only; ``exclude`` names fields
    the trainer does not use (they are then no flags, and ``check_unused`` refuses them).
    """
    return tuple(f.name for f in dataclasses.fields(cls) if f.name not in ("extra", *exclude))


def check_unused(args: Any, unused: tuple[str, ...]) -> None:
    """ValueError naming each field of ``args`` in ``unused`` that differs from its default."""
    defaults = type(args)()
    bad = [f for f in unused if getattr(args, f) != getattr(defaults, f)]
    if bad:
        raise ValueError(
            f"{type(args).__name__}: {', '.join(bad)} is not used by this trainer "
            f"(got {', '.join(f'{f}={getattr(args, f)!r}' for f in bad)})"
        )


def record_args(args: Any) -> dict[str, Any]:
    """``dataclasses.asdict(args)`` as plain data for ``config.json`` and checkpoints.

    Objects among the extra env keywords (``reward_terms``' RewardTerm objects) are
    recorded as their ``repr`` (checkpoints hold data only, never code).
    """

    def plain(v: Any) -> Any:
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        if isinstance(v, dict):
            return {str(k): plain(x) for k, x in v.items()}
        if v is None or isinstance(v, (bool, int, float, str)):
            return v
        return repr(v)

    out = dataclasses.asdict(args)
    out["extra"] = plain(out.get("extra", {}))
    return out


def env_kwargs(args: EnvArgs, training: bool = True) -> dict[str, Any]:
    """The keywords of the training env: the learning side agents, the other scripted.

    Pursuers learn against the scripted ``evader``; with ``role="evader"`` (MAPPO) the
    evader learns against the scripted ``opponent`` pursuers (``learner_kwargs``).

    ``training=False`` gives the evaluation env's: the pursuers' true bodies
    (``body_margin`` only applies in training) and random starts (``train_init`` only
    applies in training).
    """
    extra = dict(args.extra)
    if training and args.body_margin:
        if args.body_margin < 0 or not np.isfinite(args.body_margin):
            raise ValueError(
                f"body_margin must be a finite length >= 0 m, got {args.body_margin!r}"
            )
        true = pursuit_env.parallel_env(scenario=args.scenario, n_pursuers=args.pursuers, **extra)
        radius = true.unwrapped.params.radius[: args.pursuers]
        extra["pursuer_radius"] = [float(r) + args.body_margin for r in radius]
    return {
        "scenario": args.scenario,
        "n_pursuers": args.pursuers,
        "evader_policy": args.evader,
        "max_time": args.max_time,
        "reward_own_progress": args.reward_own_progress,
        "reward_collision": args.reward_collision,
        "reward_clearance": args.reward_clearance,
        "clearance_margin": args.clearance_margin,
        "reward_encirclement": args.reward_encirclement,
        "reward_exit": args.reward_exit,
        "end_on_contact": args.end_on_contact,
        **({"init": args.train_init} if training and args.train_init != "any" else {}),
        **extra,
        **learner_kwargs(args),
    }


def learner_kwargs(args: Any) -> dict[str, Any]:
    """The env keywords of ``args.role``: with ``"evader"`` the evader learns.

    The pursuers are then ``args.opponent`` (a registered policy name; with
    ``opponent_checkpoint`` run from that checkpoint) inside the env and no evader is
    scripted. Pursuers learning against a learned evader (``evader_checkpoint``): the
    evader runs that checkpoint (its role must be ``evader``). Trainers without a ``role``
    setting train the pursuers against ``args.evader``.
    """
    if getattr(args, "role", "pursuer") != "evader":
        ck = getattr(args, "evader_checkpoint", "")
        if not ck:
            return {}
        from agents.identify import identify

        info = identify(ck)  # CheckpointError naming the file when it is not one
        if info.role != "evader":
            raise ValueError(f"evader_checkpoint={ck!r} is a {info.role}'s checkpoint")
        return {"evader_policy": info.method, "evader_policy_kwargs": {"checkpoint": ck}}
    ck = getattr(args, "opponent_checkpoint", "")
    kw = {"pursuer_policy_kwargs": {"checkpoint": ck}} if ck else {}
    return {"evader_policy": None, "pursuer_policy": args.opponent, **kw}


def learner_won(args: Any, info: dict[str, Any]) -> bool:
    """Whether the learning side won the episode whose last infos are ``info``.

    Pursuers: a strict success (captured with no pursuer contact, ``is_success``).
    Evader (``args.role == "evader"``): it escaped (``Outcome.ESCAPED``).
    """
    if getattr(args, "role", "pursuer") == "evader":
        return int(info["outcome"]) == Outcome.ESCAPED
    return bool(is_success(info))


def check_env_args(args: EnvArgs) -> None:
    """ValueError naming the first bad setting of ``args``, before anything is made or written.

    ``seed`` an int >= 0, ``steps`` >= 1, ``eval_every`` >= 0, ``eval_episodes`` >= 1,
    ``hard_starts`` in [0, 1], a registered scripted ``evader``, and the training and
    evaluation envs' keywords (``env_kwargs``) valid for ``pursuit_env.config.resolve``:
    team size, time limit, scenario file, spawn boxes.
    """
    from agents import POLICIES

    check_seed(args.seed, "seed")
    check_int(args.steps, "steps", 1)
    check_int(args.eval_every, "eval_every", 0)
    check_int(args.eval_episodes, "eval_episodes", 1)
    if not (isinstance(args.hard_starts, (int, float)) and 0.0 <= args.hard_starts <= 1.0):
        raise ValueError(f"hard_starts must be a share in [0, 1], got {args.hard_starts!r}")
    if args.evader not in POLICIES:
        raise ValueError(
            f"evader must be a registered policy {sorted(POLICIES)}, got {args.evader!r}"
        )
    for training in (True, False):
        try:
            resolve(EnvConfig.from_kwargs(**env_kwargs(args, training)))
        except TypeError as exc:  # an unknown keyword among ``extra``
            raise ValueError(str(exc)) from None


def make_env(args: EnvArgs, training: bool = True) -> Any:
    """The training ParallelEnv (``env_kwargs``); ``training=False``: the evaluation env."""
    return pursuit_env.parallel_env(**env_kwargs(args, training))


def hard_start(
    env: Any, rng: np.random.Generator, gap: float = 1.0, tries: int = 100
) -> np.ndarray | None:
    """A hard starting configuration ``(n + 1, 2)`` [m] for ``env.reset(options=...)``.

    From the env's current (freshly reset) positions, one random pursuer is moved so
    that its body is a gap of U(spawn_clearance, ``gap``) m from a random obstacle part
    (half the time) or from a random teammate. These are the starts a learned pursuer
    fails most often from, and rare in uniform spawns: it has to leave a wall or a
    teammate before it chases. Every other body keeps its place; the result obeys the
    env's own spawn rules (``clear_of_obstacles``, ``spawn_gap``: clearances, moving
    obstacles' tracks, the capture radius round the evader) and its pursuer box. None if
    no such place was found in ``tries`` draws.
    """
    u = env.unwrapped
    p = u.params
    n = p.n_pursuers
    r, clear = p.radius, p.config.spawn_clearance
    if gap < clear:
        raise ValueError(f"hard_gap must be >= spawn_clearance ({clear} m), got {gap!r} m")
    pos = np.array(u.view(u.possible_agents[0]).positions, float)  # pursuers, evader last
    parts = [np.asarray(q) for o in p.scenario.obstacles for q in o.parts]
    parts += [mo.vertices + np.array(mo.offset(0.0)) for mo in p.scenario.moving_obstacles]
    edges = bool(parts)
    box = p.pursuer_spawn
    for _ in range(tries):
        i = int(rng.integers(n))
        g = rng.uniform(clear, gap)
        if edges and (rng.random() < 0.5 or n == 1):  # beside an obstacle part
            verts = parts[int(rng.integers(len(parts)))]
            k = int(rng.integers(len(verts)))
            a, b = verts[k], verts[(k + 1) % len(verts)]
            t = rng.random()
            edge = b - a
            normal = np.array([edge[1], -edge[0]]) / np.hypot(*edge)  # outward (CCW)
            q = a + t * edge + normal * (r[i] + g)
        else:  # beside a teammate
            if n == 1:  # no teammate and no obstacle: nothing is near
                return None
            j = int(rng.choice([m for m in range(n) if m != i]))
            ang = rng.uniform(0.0, 2.0 * np.pi)
            q = pos[j] + (r[i] + r[j] + g) * np.array([np.cos(ang), np.sin(ang)])
        if not (box[0] + r[i] <= q[0] <= box[2] - r[i] and box[1] + r[i] <= q[1] <= box[3] - r[i]):
            continue
        if not u.clear_of_obstacles(q, i):
            continue
        others = [m for m in range(n + 1) if m != i]
        if all(np.hypot(*(q - pos[m])) >= u.spawn_gap(i, m) for m in others):
            out = pos.copy()
            out[i] = q
            return out
    return None


def training_reset(
    env: Any, seed: int, args: EnvArgs, rng: np.random.Generator
) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
    """``env.reset(seed=seed)``, replaced by a ``hard_start`` in ``args.hard_starts`` of calls.

    ``rng`` draws the choice and the hard start (the env's own stream is untouched by
    the draw, so a run with ``hard_starts=0`` is the run without this option).
    """
    out = env.reset(seed=seed)
    if args.hard_starts > 0 and rng.random() < args.hard_starts:
        pos = hard_start(env, rng, args.hard_gap)
        if pos is not None:
            out = env.reset(options={"positions": pos})
    return out


def scale_of(env: Any, args: EnvArgs) -> np.ndarray:
    """The fixed observation scale of ``env`` (10 m, v_max, a_max, ``obstacle_length``)."""
    p = env.unwrapped.params
    return observation_scale(
        p.n_pursuers,
        env.unwrapped.config.n_obstacle_obs,
        float(p.speed[0]),
        float(p.accel[0]),
        10.0,
        args.obstacle_length,
    )


def episode_ends(
    policy: Callable[[np.ndarray], np.ndarray], args: EnvArgs, episodes: int, seed: int
) -> Iterator[dict[str, Any]]:
    """The last infos of ``episodes`` episodes of the evaluation env (seeds ``seed`` ...).

    The learning agents act with ``policy(obs (k, D)) -> actions (k, 2)`` on their raw
    observations.
    """
    env = make_env(args, training=False)
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        info: dict[str, Any] = {}
        while env.agents:
            names = list(env.agents)
            a = policy(np.stack([obs[x] for x in names]))
            obs, _, _, _, infos = env.step({x: a[i] for i, x in enumerate(names)})
            info = next(iter(infos.values()), info)
        yield info


def evaluate(
    policy: Callable[[np.ndarray], np.ndarray], args: EnvArgs, episodes: int, seed: int
) -> dict[str, float]:
    """Success rate and mean capture time [s] of a deterministic joint policy.

    ``policy(obs (n, D)) -> actions (n, 2)`` on raw observations of the learning agents.
    Success is ``learner_won``: for pursuers captured with no pursuer contact (as Table I
    counts it; with ``end_on_contact`` a contact ends it), for an evader its escape.
    """
    wins, times = 0, []
    for info in episode_ends(policy, args, episodes, seed):
        wins += learner_won(args, info)
        if info["outcome"] == Outcome.CAPTURED:
            times.append(info["time"])
    return {
        "success_rate": wins / episodes,
        "capture_time": float(np.mean(times)) if times else float("nan"),
    }


def field_docs(cls: Any) -> dict[str, str]:
    """Each field's attribute docstring in dataclass ``cls`` (the string under it), one line.

    Read from the source of ``cls`` and its bases with ``ast`` (nothing is run); a field
    a subclass re-declares without a docstring keeps its base's.
    """
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        node = ast.parse(textwrap.dedent(inspect.getsource(klass))).body[0]
        body = node.body if isinstance(node, ast.ClassDef) else []
        for item, nxt in zip(body, [*body[1:], None], strict=True):
            named = isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name)
            doc = (
                nxt.value.value
                if isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant)
                else None
            )
            if named and isinstance(doc, str):
                docs[item.target.id] = " ".join(doc.split())
    return docs


def add_fields(ap: argparse.ArgumentParser, cls: Any, fields: tuple[str, ...]) -> None:
    """One ``--flag`` per dataclass field, typed by its default (bools as --x/--no-x).

    Each flag's help is the field's docstring (``field_docs``: what it is, in which unit)
    and its default. ``--seed`` must be an int >= 0 (``pursuit_env.checks.check_seed``).
    """
    docs = field_docs(cls)
    for f in fields:
        default = getattr(cls, f)
        name = f"--{f.replace('_', '-')}"
        text = docs.get(f, "").replace("%", "%%").replace("``", "")
        help_ = f"{text} (default: %(default)s)"
        if isinstance(default, bool):
            ap.add_argument(
                name, action=argparse.BooleanOptionalAction, default=default, help=help_
            )
        elif f == "seed":
            ap.add_argument(
                name, type=flag(check_seed, "seed"), default=default, help=help_, metavar="INT"
            )
        else:
            metavar = {int: "N", float: "X"}.get(type(default), f.upper())
            ap.add_argument(name, type=type(default), default=default, help=help_, metavar=metavar)


def trainer_parser(algo: str, doc: str, cls: Any, fields: tuple[str, ...]) -> CliParser:
    """The ``pursuit-train --algo ALGO`` parser: a flag per field of ``cls`` in ``fields``.

    Beside them ``--config``, ``--resume``, ``--quiet``, ``--seeds``, ``--backend``,
    ``--address`` and ``--workers``; every flag has a help text.
    """
    ap = CliParser(
        prog=f"pursuit-train --algo {algo}",
        description=doc,
        epilog="Every algorithm: pursuit-train --help. What the settings do: docs/learned.md.",
    )
    ap.add_argument(
        "--algo", default=algo, choices=[algo], help="the algorithm (default: %(default)s)"
    )
    ap.add_argument(
        "--config",
        default=None,
        metavar="FILE",
        help="a run's config.json: rerun it with the same settings and seed (same result); "
        "flags given beside it override its values",
    )
    add_fields(ap, cls, fields)
    ap.add_argument(
        "--resume",
        action="store_true",
        help="continue the checkpoint in --out (networks, optimisers, step count) up to "
        "--steps joint env steps instead of starting afresh",
    )
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    ap.add_argument(
        "--seeds",
        default=None,
        help="several training seeds, e.g. 0,1,2: one run per seed in OUT/seed-<s>/, "
        "and the aggregate curve (mean, min-max) in OUT/curve.csv and curve.png "
        "(default: one run, of --seed)",
    )
    ap.add_argument(
        "--backend",
        choices=["process", "ray"],
        default="process",
        help="where --seeds run: local processes or Ray tasks (default: %(default)s)",
    )
    ap.add_argument(
        "--address",
        default=None,
        help="Ray cluster address, with --backend ray (default: a local Ray)",
    )
    ap.add_argument(
        "--workers",
        type=flag(check_int, "workers", lo=1),
        default=None,
        help="seeds trained at a time by --backend process, in processes (default: one per CPU)",
    )
    return ap


def run_trainer(
    algo: str,
    doc: str,
    cls: Any,
    fields: tuple[str, ...],
    train: Any,
    filename: str,
    argv: list[str] | None,
    check: Callable[[Any], None] | None = None,
) -> int:
    """Parse ``pursuit-train --algo ALGO`` flags into ``cls``, train, name the checkpoint.

    With ``--config FILE`` (a run's ``config.json``, ``training.rerun``) the file's
    settings replace the defaults and the flags given beside it override them. Every
    flag is checked before anything is written (the file, ``check_env_args``, then the
    trainer's own ``check``, ``--seeds``, ``--workers``): a bad one is one line on stderr
    and exit code 2, and ``--out`` is not created. With ``--seeds`` each seed's folder gets
    its run's ``COMMAND`` and ``OUT/COMMAND`` is the ``--seeds`` command, once all ran.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = trainer_parser(algo, doc, cls, fields)
    extra: dict[str, Any] = {}
    path = config_flag(argv)
    if path is not None:
        try:
            data = read_config(path)
            config_algo(data, path, algo)
            values = config_values(data, path, algo, cls, fields)
        except ValueError as exc:
            ap.error(str(exc))
        extra = values.pop("extra", {})
        ap.set_defaults(**values)
    a = ap.parse_args(argv)
    if a.config != path:  # an abbreviation (--conf FILE) that config_flag did not see
        ap.error(f"write --config in full (--config FILE or --config=FILE), got {a.config!r}")
    args = cls(**{f: getattr(a, f) for f in fields}, extra=extra)
    try:
        check_env_args(args)
        if check is not None:
            check(args)
    except ValueError as exc:
        where = (
            "" if path is None else f" (the settings of --config {path} and the flags beside it)"
        )
        ap.error(f"{exc}{where}")
    if a.seeds is None:
        if a.backend != "process" or a.address:
            ap.error("--backend ray and --address go with --seeds")
        out = train(args, resume=a.resume, progress=not a.quiet)
        print(f"wrote {out / filename}")
        return 0
    from training.seeds import parse_seeds, run_seeds

    try:
        seeds = parse_seeds(a.seeds)
    except ValueError as exc:
        ap.error(str(exc))
    try:
        folders = run_seeds(train, args, seeds, a.resume, a.backend, a.address, a.workers)
    except (ValueError, ImportError, FileNotFoundError) as exc:
        print(f"pursuit-train: {exc}", file=sys.stderr)
        return 2
    write_command(args.out, algo, args, fields, ("--seeds", ",".join(map(str, seeds))))
    for f in folders:
        print(f"wrote {f / filename}")
    print(f"wrote {Path(args.out) / 'curve.csv'} (across seeds {a.seeds})")
    return 0


def plot_curve(csv_path: Path, png: Path) -> None:
    """Plot a run's ``curve.csv`` (the periodic success rate) to ``png``.

    Against env steps and, when the file has a ``wall_time`` column, against wall time [s]
    beside it.
    """
    rows = list(csv.DictReader(csv_path.open()))
    if not rows:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rate = [float(r["success_rate"]) for r in rows]
    axes_of = [("step", "env steps")]
    if "wall_time" in rows[0]:
        axes_of.append(("wall_time", "wall time [s]"))
    fig, axes = plt.subplots(1, len(axes_of), figsize=(4 * len(axes_of) + 1, 3), squeeze=False)
    for ax, (key, label) in zip(axes[0], axes_of, strict=True):
        ax.plot([float(r[key]) for r in rows], rate, "o-")
        ax.set_xlabel(label)
        ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("success rate (eval)")
    fig.tight_layout()
    fig.savefig(png, dpi=80)
    plt.close(fig)
