"""pursuit-demo: watch one episode in a window, or save it as a GIF/MP4.

``pursuit-demo --scenario dense --method becbvc --evader mcp --save run.gif``;
``--evader human`` lets a person steer the evader with the arrow keys or WASD. Every
flag is checked, and the env made, before the episode runs or anything is written: a bad
one is one line on stderr and exit code 2. ``--grid DIR/grid.json`` runs one trial of a
``pursuit-eval`` grid as the grid ran it (its env settings, its methods' and evaders'
parameters, learned checkpoints): with that trial's ``--scenario --method --evader
--pursuers --init --seed`` (``report.html`` gives the whole command for every trial), it
prints the outcome and time of its ``trials.csv`` row.

``--checkpoint PATH`` watches a trained policy: a training folder, its checkpoint file or
a shipped actor file. The file says what it is (``agents.identify``): the method that
runs it and its role. A pursuers' checkpoint runs the pursuers (``--method`` may be
left out, or must name that method), an evader's the evader (``pursuit-train --role
evader``); ``--scenario``, ``--pursuers`` and the other side's policy (``--evader``,
or for an evader's checkpoint ``--method``: the pursuers it was trained against) not
given default to the ones it was trained with. The flag may be given once per role (a
learned evader's checkpoint beside a pursuers' one). ``--evader learned-<method>`` runs
a learned evader by name (``agents.shipped``), ``--method <learned>-shield`` a learned
pursuer inside the shield.
A path that is not a checkpoint is refused with its ``CheckpointError``, exit code 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

import pursuit_env
from agents import POLICIES, make_policy, resolve_policy
from pursuit_env.checks import CliParser, check_int, check_seed, flag
from pursuit_env.outcome import Outcome
from pursuit_env.registry import make_registered_policy

DEFAULT_SCENARIO = "dense"
"""The scenario without ``--scenario`` (and without a ``--checkpoint`` that names one)."""

DEFAULT_METHOD = "becbvc"
"""The pursuers' policy without ``--method`` or a pursuer ``--checkpoint``."""

DEFAULT_EVADER = "mcp"
"""The evader's policy without ``--evader`` (and without a ``--checkpoint`` trained
against a registered one)."""


def main(argv: list[str] | None = None) -> int:
    """Run the demo CLI; returns the process exit code."""
    ap = CliParser(prog="pursuit-demo", description=__doc__.splitlines()[0])
    ap.add_argument(
        "--scenario",
        default=None,
        help="built-in name or a .toml/.json file (default: a --checkpoint's, else dense)",
    )
    ap.add_argument(
        "--method",
        default=None,
        help=f"pursuer policy: {sorted(POLICIES)} (default: a pursuer --checkpoint's "
        f"method, else {DEFAULT_METHOD})",
    )
    ap.add_argument(
        "--evader",
        default=None,
        help=f"evader policy: {sorted(POLICIES)} (default: the one a --checkpoint was "
        f"trained against, else {DEFAULT_EVADER})",
    )
    ap.add_argument(
        "--checkpoint",
        action="append",
        default=None,
        metavar="PATH",
        help="a learned policy's checkpoint (training folder, checkpoint file or shipped "
        "actor file): the file says its method and role (today: pursuer); once per role",
    )
    ap.add_argument(
        "--pursuers",
        type=int,
        default=None,
        help="number of pursuers (default: a --checkpoint's, else the scenario's)",
    )
    ap.add_argument(
        "--seed",
        type=flag(check_seed, "seed"),
        default=0,
        help="an int >= 0 (default: %(default)s)",
    )
    ap.add_argument("--init", default=None, help="initial configuration (any, encircled, ...)")
    ap.add_argument(
        "--grid",
        default=None,
        help="a pursuit-eval grid.json: run the trial with that grid's settings",
    )
    ap.add_argument("--max-time", type=float, default=None, help="episode limit [s]")
    ap.add_argument("--save", default=None, help="write the episode to a .gif (or .mp4)")
    ap.add_argument(
        "--fps",
        type=flag(check_int, "fps", lo=1),
        default=15,
        help="frames per second of the saved video [1/s] (default: %(default)s)",
    )
    args = ap.parse_args(argv)
    learned = _learned(ap, args)
    if args.grid is None:
        for role, name in (("method", args.method), ("evader", args.evader)):
            if name not in POLICIES and resolve_policy(name) is None:
                ap.error(f"unknown --{role} {name!r}; available: {sorted(POLICIES)}")
    kwargs = {"scenario": args.scenario}
    if args.pursuers is not None:
        kwargs["n_pursuers"] = args.pursuers
    if args.max_time is not None:
        kwargs["max_time"] = args.max_time
    if args.init is not None:
        kwargs["init"] = args.init
    if args.evader == "human" and args.save:
        ap.error("--evader human needs the window: drop --save")
    if args.save is not None and Path(args.save).suffix.lower() not in (".gif", ".mp4"):
        ap.error(f"--save must name a .gif or .mp4 file, got {args.save!r}")
    if args.save is not None and Path(args.save).is_dir():
        ap.error(f"--save {args.save} is a folder; name a .gif or .mp4 file")
    mode = "rgb_array" if args.save else "human"
    if args.grid is not None:
        env, policies = _grid_trial(ap, args, mode)
    else:
        try:
            env = pursuit_env.parallel_env(render_mode=mode, **kwargs)
        except (ValueError, TypeError) as exc:
            ap.error(str(exc))
        policies = _policies(ap, args, env, learned)
    _, infos = env.reset(seed=args.seed)
    _check_learned(ap, env, policies, learned)
    for k, a in enumerate(env.possible_agents):
        policies[a].reset(seed=args.seed * 1009 + k)
    frames = [env.render()] if args.save else []
    steps = int(np.ceil(env.params.max_time / env.params.dt))
    info = next(iter(infos.values()))
    with tqdm(total=steps, desc="episode", unit="step") as bar:
        while env.agents:
            _, _, _, _, infos = env.step({a: policies[a].act(env.view(a)) for a in env.agents})
            info = next(iter(infos.values()))
            bar.update(1)
            if args.save:
                frames.append(env.render())
    env.close()
    print(
        f"outcome={Outcome(info['outcome']).label} time={info['time']:.2f} s "
        f"d_c={info['capture_distance']:.2f} m contacts={info['contacts']} "
        f"pursuers={args.method} evader={args.evader}"
    )
    if args.save:
        out = Path(args.save)
        out.parent.mkdir(parents=True, exist_ok=True)
        _write_video(out, frames[:: max(1, len(frames) // 600)], args.fps)
        print(f"wrote {out} ({len(frames)} frames)")
    return 0


def _learned(ap: argparse.ArgumentParser, args: argparse.Namespace) -> dict[str, Any]:
    """The ``--checkpoint`` files by role (``agents.identify``); fills the flags they imply.

    ``args.method``, ``args.evader``, ``args.scenario`` and ``args.pursuers`` left out
    take the pursuer checkpoint's method and training settings, else ``DEFAULT_METHOD``,
    ``DEFAULT_EVADER`` and ``DEFAULT_SCENARIO``. A path that is not a checkpoint, two of
    one role, ``--grid`` beside it, or a ``--method`` other than the checkpoint's is one
    line on stderr and exit code 2.
    """
    learned: dict[str, Any] = {}
    for path in args.checkpoint or []:
        from agents.identify import identify  # torch only with a checkpoint

        try:
            info = identify(path)
        except ValueError as exc:  # CheckpointError
            ap.error(str(exc))
        if info.role in learned:
            ap.error(
                f"--checkpoint {path} and {learned[info.role].path} are both {info.role} "
                "policies; give one per role"
            )
        learned[info.role] = info
    if learned and args.grid is not None:
        ap.error("--checkpoint and --grid do not go together (the grid names its checkpoints)")
    mine = learned.get("pursuer")
    if mine is not None:
        if args.method not in (None, mine.method):
            ap.error(f"--method {args.method} but --checkpoint {mine.path} is a {mine.method} one")
        args.method = mine.method
        cfg = mine.config
        trained_against = cfg.get("evader")
        if args.evader is None and trained_against in POLICIES and "evader" not in learned:
            args.evader = trained_against
        if args.scenario is None and isinstance(cfg.get("scenario"), str):
            args.scenario = cfg["scenario"]
        n = cfg.get("pursuers", cfg.get("n_pursuers"))
        if args.pursuers is None and isinstance(n, int) and not isinstance(n, bool):
            args.pursuers = n
    theirs = learned.get("evader")
    if theirs is not None:
        if args.evader not in (None, theirs.method):
            ap.error(
                f"--evader {args.evader} but --checkpoint {theirs.path} is a {theirs.method} one"
            )
        args.evader = theirs.method
        cfg = theirs.config
        if args.method is None and isinstance(cfg.get("opponent"), str):
            args.method = cfg["opponent"]
        if args.scenario is None and isinstance(cfg.get("scenario"), str):
            args.scenario = cfg["scenario"]
        n = cfg.get("pursuers", cfg.get("n_pursuers"))
        if args.pursuers is None and isinstance(n, int) and not isinstance(n, bool):
            args.pursuers = n
    args.method = args.method or DEFAULT_METHOD
    args.evader = args.evader or DEFAULT_EVADER
    args.scenario = args.scenario or DEFAULT_SCENARIO
    return learned


def _policies(
    ap: argparse.ArgumentParser, args: argparse.Namespace, env: Any, learned: dict[str, Any]
) -> dict[str, Any]:
    """One policy per agent: its role's ``--checkpoint`` if given, else ``--method``/``--evader``.

    A checkpoint whose weights do not load is one line on stderr and exit code 2.
    """

    def build(role: str, name: str) -> Any:
        info = learned.get(role)
        try:
            if info is None:  # a registered name, ``<learned>-shield`` or ``learned-<m>``
                return make_registered_policy(name)
            return make_policy(info.method, checkpoint=str(info.path))
        except ValueError as exc:  # CheckpointError: the file's weights do not fit
            ap.error(str(exc))

    return {
        a: build("evader", args.evader) if a.startswith("evader") else build("pursuer", args.method)
        for a in env.possible_agents
    }


def _check_learned(
    ap: argparse.ArgumentParser, env: Any, policies: dict[str, Any], learned: dict[str, Any]
) -> None:
    """Act once with each learned role on the first observation.

    A checkpoint trained for another team size or observation is refused (one line on
    stderr, exit code 2) before the episode runs.
    """
    for role, info in learned.items():
        agent = next(a for a in env.agents if a.startswith(role))
        try:
            policies[agent].act(env.view(agent))
        except ValueError as exc:
            ap.error(f"--checkpoint {info.path}: {exc}")


def _grid_trial(ap: argparse.ArgumentParser, args: argparse.Namespace, mode: str) -> tuple:
    """The env and policies of one trial of the grid in ``args.grid`` (``eval.grid``)."""
    import json

    from eval.grid import Grid, make_env, make_policies

    try:
        meta = json.loads(Path(args.grid).read_text())
        meta.pop("checkpoints", None)  # what the grid ran with (eval.grid.checkpoints_used)
        grid = Grid(**meta)
        grid.validate()
    except (OSError, UnicodeDecodeError, ValueError, TypeError) as exc:
        ap.error(f"--grid {args.grid}: not a pursuit-eval grid.json ({exc})")
    if args.method not in grid.methods or args.evader not in grid.evaders:
        ap.error(f"--grid {args.grid} runs methods {grid.methods} and evaders {grid.evaders}")
    env_kw = dict(grid.env)
    if args.max_time is not None:
        env_kw["max_time"] = args.max_time
    spec = {
        "method": args.method,
        "evader": args.evader,
        "scenario": args.scenario,
        "n_pursuers": args.pursuers,
        "init": args.init or grid.init,
        "seed": args.seed,
        "env": env_kw,
        "method_kwargs": dict(grid.method_kwargs.get(args.method, {})),
        "evader_kwargs": dict(grid.evader_kwargs.get(args.evader, {})),
    }
    try:
        env = make_env(spec, render_mode=mode)
    except (ValueError, TypeError) as exc:
        ap.error(str(exc))
    policies = make_policies(spec, env)
    for p in policies.values():  # as the grid's trials run (eval.grid.run_episode)
        if hasattr(p, "record_trace"):
            p.record_trace = False
    return env, policies


def _write_video(path: Path, frames: list[np.ndarray], fps: int) -> None:
    from PIL import Image

    if path.suffix.lower() == ".mp4":
        try:
            import imageio.v3 as iio
        except ImportError:
            sys.exit("--save .mp4 needs imageio[ffmpeg]; use .gif instead")
        iio.imwrite(path, np.stack(frames), fps=fps)
        return
    images = [Image.fromarray(f).quantize(colors=64) for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=1000 // fps, loop=0)


if __name__ == "__main__":
    sys.exit(main())
