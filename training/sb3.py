"""PS-PPO: parameter-sharing PPO (stable-baselines3) for the pursuers, against a scripted evader.

Not MADDPG: one policy network and one value network shared by every pursuer, each
pursuer's transitions being separate samples of the same single-agent problem
(independent learning with shared parameters, Gupta et al. 2017; Terry et al. 2020).
``pursuit_env.wrappers.sb3.SB3VecEnv`` turns ``n_envs`` worlds of the batched env (with
``evader_policy=`` set, so every agent has the same spaces) into an SB3 VecEnv with one
slot per pursuer of each world, passing time-limit truncations on so that PPO bootstraps
at ``max_time`` (``--vec-env supersuit`` builds the same slots through SuperSuit). Observations
are scaled to order one by the fixed ``agents.networks.observation_scale`` (stored in the
checkpoint, so execution applies the same factors), not by running statistics.

``steps`` counts joint env steps, as for MADDPG: SB3 sees ``steps * n_pursuers``
agent transitions. With ``role="evader"`` the one evader learns instead, against the
scripted ``opponent`` pursuers inside the env (one slot per world; its success is its
escape). Checkpoint folder: ``sb3.zip`` (``PPO.save``; read back as data only, see
``load_weights``), ``config.json``
(format ``pursuit-sb3-1``, obs_dim, n_pursuers, obs_scale, the settings), ``curve.csv``
/ ``curve.png`` (periodic evaluation: success rate, mean capture time) and ``logs/``
(CSV and TensorBoard).
"""

from __future__ import annotations

import json
import random
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

import pursuit_env
from agents.checkpoints import CheckpointError, check_finite, check_state_dict
from agents.sb3_policy import (
    SB3_FORMAT,
    SB3_WEIGHTS,
    SB3Pursuer,
    read_sb3_config,
    read_sb3_weights,
)
from pursuit_env.checks import CliParser
from pursuit_env.files import write_atomic
from training.common import (
    MADDPG_ENV_FIELDS,
    EnvArgs,
    check_unused,
    cli_fields,
    env_kwargs,
    evaluate,
    make_env,
    plot_curve,
    record_args,
    run_trainer,
    scale_of,
    trainer_parser,
)
from training.rerun import write_command


@dataclass
class SB3Args(EnvArgs):
    """PS-PPO settings (each is a ``pursuit-train --algo sb3`` flag)."""

    out: str = "runs/sb3"
    n_envs: int = 4
    """Env copies stacked, a count (each gives n_pursuers slots)."""
    env_workers: int = 1
    """Processes stepping those worlds (``vector_env(workers=)``, ``native`` only): 2 uses
    both cores of a 2-core machine; the same results bit for bit."""
    n_steps: int = 256
    """PPO rollout length per slot [env steps]."""
    batch: int = 512
    """PPO minibatch size [agent transitions]."""
    epochs: int = 10
    """PPO epochs (passes) per rollout, a count."""
    lr: float = 3e-4
    """Learning rate (Adam's step size; unitless)."""
    gamma: float = 0.99
    """Discount factor per env step (unitless, in [0, 1])."""
    gae_lambda: float = 0.95
    """GAE's lambda (unitless, in [0, 1])."""
    clip_range: float = 0.2
    """PPO's ratio clip (unitless)."""
    ent_coef: float = 0.0
    """Weight of the entropy bonus in the loss (unitless)."""
    hidden: int = 64
    """Hidden width of the policy and value networks (two layers each) [units]."""
    vec_env: str = "native"
    """``native`` (the batched env's SB3 VecEnv) or ``supersuit`` (same slots and seeds)."""
    role: str = "pursuer"
    """Which side learns: ``pursuer`` (every pursuer, against the scripted ``evader``) or
    ``evader`` (one evader, against the scripted ``opponent`` pursuers)."""
    opponent: str = "becbvc"
    """With ``role`` evader: the pursuers' policy, a registered name (``becbvc``, ``sh``,
    ``am``, ``mappo-shield``, ...)."""


def learners(args: SB3Args) -> int:
    """Slots per world: the pursuers, or the one learning evader (``role`` evader)."""
    return 1 if args.role == "evader" else args.pursuers


def check_args(args: SB3Args) -> None:
    """ValueError naming a bad ``role`` or ``opponent``.

    The env's keywords are checked by ``check_env_args``.
    """
    from pursuit_env.single import ROLES

    if args.role not in ROLES:
        raise ValueError(f"role must be one of {list(ROLES)}, got {args.role!r}")
    if args.role == "evader" and (not isinstance(args.opponent, str) or not args.opponent):
        raise ValueError(f"opponent must be a registered policy name, got {args.opponent!r}")
    w = args.env_workers
    if isinstance(w, bool) or not isinstance(w, int) or not 1 <= w <= max(args.n_envs, 1):
        raise ValueError(f"env_workers must be an integer in [1, n_envs={args.n_envs}], got {w!r}")
    if w > 1 and args.vec_env != "native":
        raise ValueError(f"env_workers={w} splits the native vector env; vec_env={args.vec_env!r}")


def make_vec_env(args: SB3Args) -> tuple[Any, np.ndarray, int]:
    """The SB3 VecEnv of scaled observations; returns (venv, scale, obs_dim).

    ``args.vec_env``: ``"native"`` (``pursuit_env.wrappers.sb3.SB3VecEnv`` on
    ``pursuit_env.vector_env``) or ``"supersuit"`` (SuperSuit's vector env with final
    infos kept); both give the same slots, seeds and observations.
    """
    env = make_env(args)
    scale = scale_of(env, args)
    box = env.observation_space(env.possible_agents[0])
    if args.vec_env == "native":
        from pursuit_env.wrappers.sb3 import SB3VecEnv

        venv = pursuit_env.vector_env(
            num_envs=args.n_envs, workers=args.env_workers, **env_kwargs(args)
        )
        return SB3VecEnv(venv, obs_scale=scale), scale, int(box.shape[0])
    if args.vec_env != "supersuit":
        raise ValueError(f"vec_env must be 'native' or 'supersuit', got {args.vec_env!r}")
    import gymnasium
    import supersuit as ss

    from pursuit_env.wrappers.supersuit import pettingzoo_env_to_vec_env

    space = gymnasium.spaces.Box(-np.inf, np.inf, box.shape, np.float32)
    env = ss.observation_lambda_v0(
        env, lambda obs, _space: (obs * scale).astype(np.float32), lambda _s: space
    )
    venv = pettingzoo_env_to_vec_env(env)  # final infos kept, timeouts bootstrapped
    venv = ss.concat_vec_envs_v1(venv, args.n_envs, num_cpus=0, base_class="gymnasium")
    return _seeded_sb3_vec_env(venv), scale, int(box.shape[0])


def _seeded_sb3_vec_env(venv: Any) -> Any:
    """SuperSuit's SB3 wrapper, with the ``seed`` SB3 2.x calls (SuperSuit 3.11 lacks it).

    SB3 seeds a VecEnv by ``seed(s)`` then ``reset()``; the seed is kept and passed to
    the first reset (env copy i gets ``s + i``); later episodes continue each copy's RNG.
    """
    from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

    class Seeded(SB3VecEnvWrapper):
        _pending: int | None = None

        def seed(self, seed: int | None = None) -> list[None]:
            self._pending = seed
            return [None] * self.num_envs

        def reset(self, seed: int | None = None, options: Any = None) -> np.ndarray:
            s = self._pending if seed is None else seed
            self._pending = None
            obs, self.reset_infos = self.venv.reset(seed=s, options=options)
            return obs

    return Seeded(venv)


def _write_config(
    out: Path, args: SB3Args, obs_dim: int, scale: np.ndarray, step: int, n_timesteps: int
) -> None:
    config = {
        "format": SB3_FORMAT,
        "algo": "ppo",
        **record_args(args),
        "obs_dim": obs_dim,
        "n_pursuers": args.pursuers,
        "obs_scale": [float(x) for x in scale],
        "step": step,
        "num_timesteps": n_timesteps,
    }
    write_atomic(out / "config.json", json.dumps(config, indent=2).encode())


def save_model(model: Any, zip_path: Path) -> None:
    """``model.save`` (SB3's zip) into memory, then ``write_atomic`` to ``zip_path``."""
    import io

    buf = io.BytesIO()
    model.save(buf)
    write_atomic(zip_path, buf.getvalue())


def load_weights(
    model: Any,
    zip_path: Path,
    cfg_path: Path,
    obs_dim: int,
    n: int,
    n_pursuers: int | None = None,
    role: str = "pursuer",
) -> None:
    """Resume ``model`` (a PPO built from the same settings) from a checkpoint, as data only.

    Reads ``config.json`` and the zip's ``policy.pth`` and ``policy.optimizer.pth``
    (``agents.sb3_policy.read_sb3_weights``), checks them against ``model``, loads them with
    SB3's ``set_parameters`` and restores the step count. SB3's ``PPO.load`` is not used:
    it unpickles the zip's ``data`` entry. ``n``: slots per world (the learning agents),
    ``n_pursuers`` the team size (default ``n``), ``role`` the side that learns. Raises
    CheckpointError naming the file.
    """
    cfg = read_sb3_config(cfg_path)
    team = n if n_pursuers is None else n_pursuers
    if cfg["obs_dim"] != obs_dim or cfg["n_pursuers"] != team:
        raise CheckpointError(f"checkpoint {zip_path} does not match this env (obs/agents)")
    if cfg.get("role", "pursuer") != role:
        raise CheckpointError(
            f"checkpoint {zip_path} trained role={cfg.get('role', 'pursuer')!r}, this run "
            f"{role!r}; resume it with the same role"
        )
    params = read_sb3_weights(zip_path, SB3_WEIGHTS)
    check_state_dict(params["policy"], model.policy.state_dict(), zip_path, "policy.pth")
    check_finite(params["policy.optimizer"], zip_path, "policy.optimizer.pth")
    steps = cfg.get("num_timesteps")
    if steps is None and isinstance(cfg.get("step"), int):  # written before num_timesteps
        steps = cfg["step"] * n  # SB3 counts n agent transitions per joint step
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
        raise CheckpointError(f"checkpoint {cfg_path}: num_timesteps={steps!r} is not a count")
    try:
        model.set_parameters(params, exact_match=True, device="cpu")
    except (ValueError, KeyError, TypeError, RuntimeError) as exc:
        raise CheckpointError(f"checkpoint {zip_path}: the weights do not fit: {exc}") from None
    model.num_timesteps = steps


def make_ppo(args: SB3Args, venv: Any) -> Any:
    """stable-baselines3's PPO with ``args``' hyperparameters on ``venv`` (CPU, seeded)."""
    from stable_baselines3 import PPO

    return PPO(
        "MlpPolicy",
        venv,
        learning_rate=args.lr,
        n_steps=args.n_steps,
        batch_size=args.batch,
        n_epochs=args.epochs,
        gamma=args.gamma,
        gae_lambda=args.gae_lambda,
        clip_range=args.clip_range,
        ent_coef=args.ent_coef,
        policy_kwargs={"net_arch": [args.hidden, args.hidden]},
        seed=args.seed,
        device="cpu",
        verbose=0,
    )


def progress_callback(
    model: Any, args: SB3Args, out: Path, obs_dim: int, scale: np.ndarray, progress: bool
) -> Any:
    """An SB3 callback: a tqdm bar over joint steps, evaluations and checkpoints.

    Every ``eval_every`` joint steps it evaluates (a row of ``curve.csv``) and saves.
    """
    from stable_baselines3.common.callbacks import BaseCallback
    from tqdm import tqdm

    n = learners(args)
    zip_path, curve_path = out / "sb3.zip", out / "curve.csv"
    t0 = time.perf_counter()

    def act(obs: np.ndarray) -> np.ndarray:
        a, _ = model.predict(obs.astype(np.float32), deterministic=True)
        return np.clip(a, -1.0, 1.0)

    class Progress(BaseCallback):
        """tqdm bar over joint steps; periodic evaluation and checkpoint."""

        def _on_training_start(self) -> None:
            self.bar = tqdm(
                total=args.steps,
                initial=self.num_timesteps // n,
                desc="ps-ppo",
                unit="step",
                disable=not progress,
            )
            every = max(args.eval_every, 1)
            self.next_eval = (self.num_timesteps // n // every + 1) * every

        def _on_step(self) -> bool:
            joint = self.num_timesteps // n
            self.bar.update(min(joint, args.steps) - self.bar.n)
            if args.eval_every and joint >= self.next_eval:
                self.next_eval += args.eval_every
                ev = evaluate(lambda o: act(o * scale), args, args.eval_episodes, seed=10_000)
                with curve_path.open("a") as f:
                    f.write(
                        f"{joint},{ev['success_rate']},{ev['capture_time']},"
                        f"{time.perf_counter() - t0:.1f}\n"
                    )
                self.logger.record("eval/success_rate", ev["success_rate"])
                self.logger.record("eval/capture_time", ev["capture_time"])
                self.bar.set_postfix(success=ev["success_rate"])
                save_model(model, zip_path)
                _write_config(out, args, obs_dim, scale, joint, self.num_timesteps)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    return Progress()


def train(args: SB3Args, resume: bool = False, progress: bool = True) -> Path:
    """Train PS-PPO; returns the output folder (``sb3.zip``, ``config.json``, ``curve.csv``).

    ``COMMAND`` (``training.rerun.write_command``) is written first: the command line
    that reruns these settings.
    """
    from stable_baselines3.common.logger import configure

    check_unused(args, MADDPG_ENV_FIELDS)  # hard starts need MADDPG's own reset loop
    check_args(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_command(out, "sb3", args, CLI_FIELDS)
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    torch.set_num_threads(1)
    venv, scale, obs_dim = make_vec_env(args)
    n = learners(args)
    total = args.steps * n  # SB3 counts agent transitions
    zip_path = out / "sb3.zip"
    model = make_ppo(args, venv)
    if resume and zip_path.exists():
        load_weights(model, zip_path, out / "config.json", obs_dim, n, args.pursuers, args.role)
    else:
        resume = False
        (out / "curve.csv").write_text("step,success_rate,capture_time,wall_time\n")
    model.set_logger(configure(str(out / "logs"), ["csv", "tensorboard"]))
    callback = progress_callback(model, args, out, obs_dim, scale, progress)
    remaining = max(0, total - model.num_timesteps)
    model.learn(remaining, callback=callback, reset_num_timesteps=not resume)
    save_model(model, zip_path)
    _write_config(out, args, obs_dim, scale, model.num_timesteps // n, model.num_timesteps)
    venv.close()
    plot_curve(out / "curve.csv", out / "curve.png")
    return out


CLI_FIELDS = cli_fields(SB3Args, exclude=MADDPG_ENV_FIELDS)
"""SB3Args fields exposed as ``pursuit-train --algo sb3`` flags."""


def parser() -> CliParser:
    """The ``pursuit-train --algo sb3`` parser (``training.common.trainer_parser``)."""
    return trainer_parser("sb3", __doc__.splitlines()[0], SB3Args, CLI_FIELDS)


def main(argv: list[str] | None = None) -> int:
    """``pursuit-train --algo sb3 ...``."""
    doc = __doc__.splitlines()[0]
    return run_trainer("sb3", doc, SB3Args, CLI_FIELDS, train, "sb3.zip", argv, check_args)


__all__ = ["SB3Args", "SB3Pursuer", "evaluate", "main", "make_vec_env", "train"]
