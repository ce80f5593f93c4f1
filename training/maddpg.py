"""MADDPG (Lowe et al. 2017) for the pursuers of pursuit_env, against a scripted evader.

Reads top to bottom: arguments, the update, the loop (the networks are
``training.maddpg_nets``, the replay buffer ``training.replay``). MATD3 is this update
with three options (``twin_critics``, ``target_noise``, ``policy_delay``); parameter
sharing is ``share`` (the shared networks of ``maddpg_nets``). Decentralised actors
(``agents.networks.make_actor``: tanh-bounded), one centralised critic per pursuer over
all observations and all actions, target networks with polyak averaging
(stable-baselines3's ``polyak_update``), the critic's target masked by
``1 - terminated`` only (a truncated episode bootstraps), Gaussian exploration noise
(stable-baselines3's ``NormalActionNoise``) decaying linearly, gradient-norm clipping,
and stable-baselines3's logger for CSV and TensorBoard. Seeded in Python, numpy, torch
and the env, so the same seed gives the same updates.

Hyperparameter defaults follow the paper's MADDPG code (docs/learned.md):
lr 1e-4 / 1e-3, gamma 0.95, tau 0.01, batch 256, buffer 5e5; hidden 64.
"""

from __future__ import annotations

import functools
import json
import random
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.utils import polyak_update

from agents.checkpoints import CheckpointError, check_finite, check_state_dict, torch_bytes
from agents.learned import FORMAT, LearnedPursuer, load_checkpoint
from pursuit_env.checks import CliParser
from pursuit_env.files import write_atomic
from training.common import (
    EnvArgs,
    cli_fields,
    make_env,
    plot_curve,
    record_args,
    run_trainer,
    scale_of,
    trainer_parser,
    training_reset,
)
from training.common import evaluate as evaluate_policy
from training.maddpg_nets import Actors, Critic, SharedActors, SharedCritic
from training.replay import Buffer
from training.rerun import write_command


@dataclass
class Args(EnvArgs):
    """MADDPG settings (each is a ``pursuit-train --algo maddpg`` flag)."""

    steps: int = 200_000
    out: str = "runs/maddpg"
    eval_every: int = 10_000
    obs_scale: bool = True
    """Scale observations to order one inside the actor and critic
    (``agents.networks.observation_scale``; 10 m, v_max, a_max)."""
    lr_actor: float = 1e-4
    """Actors' learning rate (Adam's step size; unitless)."""
    lr_critic: float = 1e-3
    """Critics' learning rate (Adam's step size; unitless)."""
    gamma: float = 0.95
    """Discount factor per env step (unitless, in [0, 1])."""
    tau: float = 0.01
    """Polyak averaging weight of the target networks per update (unitless)."""
    batch: int = 256
    """Transitions (joint env steps) per update's minibatch."""
    buffer: int = 500_000
    """Replay buffer size [joint env steps]."""
    hidden: int = 64
    """Actor hidden width (two layers) [units]."""
    critic_hidden: int = 128
    """Critic hidden width (two layers) [units]."""
    learning_starts: int = 2_000
    """Uniform random actions until this many joint env steps."""
    train_every: int = 4
    """Joint env steps between update rounds (one update per agent each)."""
    noise_start: float = 0.3
    """Exploration noise std at step 0, in action units (commands are in [-1, 1])."""
    noise_end: float = 0.05
    """Exploration noise std at the last step, in action units (linear decay)."""
    grad_clip: float = 0.5
    """Largest gradient norm of each network per update (unitless)."""
    range_features: bool = False
    """Hand the actors and critics each offset's range and closing speed
    (``agents.networks.range_features``) beside the observation."""
    twin_critics: bool = False
    """TD3's clipped double-Q (Fujimoto et al. 2018; MATD3, Ackermann et al. 2019): two
    critics per pursuer, the target takes their minimum. Pessimism at the edge of a
    contact, where one smooth critic over-estimates."""
    target_noise: float = 0.0
    """TD3's target policy smoothing: clipped Gaussian noise (std, in action units; clip
    2.5 std) on the target actions."""
    policy_delay: int = 1
    """Critic updates per actor (and target) update, a count (TD3: 2)."""
    share: bool = False
    """Parameter sharing: one actor and one centralised critic for all pursuers, each
    fed the pursuer's one-hot index (BenchMARL's default for homogeneous agents); the
    exported actors are per pursuer as without sharing (the index folded into the bias)."""


def critic_targets(
    reward: torch.Tensor, terminated: torch.Tensor, next_q: torch.Tensor, gamma: float
) -> torch.Tensor:
    """``y = r + gamma (1 - terminated) Q'(x', mu'(o'))``: truncation still bootstraps."""
    return reward + gamma * (1.0 - terminated) * next_q


class MADDPG:
    """Actors, critics, their targets and optimisers for n pursuers.

    Networks are separate per pursuer (``Actors``, ``Critic``: stacked members), so
    Adam and the per-network gradient clipping act on each exactly as on n separate
    networks; one batched update serves all n.
    """

    def __init__(
        self, n: int, obs_dim: int, args: Args, scale: Any = None, features: Any = None
    ) -> None:
        """Build the networks (call after seeding torch).

        ``scale`` scales observations; ``features`` (n_pursuers, n_obstacle_obs) adds
        range features to them.
        """
        self.n, self.obs_dim, self.args = n, obs_dim, args
        self.features = None if features is None else tuple(int(x) for x in features)
        h, hc = args.hidden, args.critic_hidden
        if args.share and args.twin_critics:
            raise ValueError("twin_critics is not available with share=True")
        if args.policy_delay < 1 or args.target_noise < 0:
            raise ValueError(
                f"policy_delay must be >= 1 and target_noise >= 0, got "
                f"{args.policy_delay!r} and {args.target_noise!r}"
            )
        actors = SharedActors if args.share else Actors
        if args.share:
            critic: Any = functools.partial(SharedCritic, n, obs_dim, hc, scale, features)
        else:
            critic = functools.partial(Critic, n, obs_dim, hc, scale, features, args.twin_critics)
        self.actors = actors(n, obs_dim, h, scale, features)
        self.critics = critic()
        self.actors_t = actors(n, obs_dim, h, scale, features)
        self.critics_t = critic()
        self.actors_t.load_state_dict(self.actors.state_dict())
        self.critics_t.load_state_dict(self.critics.state_dict())
        self.opt_a = torch.optim.Adam(self.actors.parameters(), lr=args.lr_actor)
        self.opt_c = torch.optim.Adam(self.critics.parameters(), lr=args.lr_critic)
        self.updates = 0

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic joint action ``(n, 2)`` for observations ``(n, D)``."""
        with torch.no_grad():
            o = torch.as_tensor(obs, dtype=torch.float32)[None]
            return self.actors(o)[0].numpy()

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        """One critic step per pursuer; every ``policy_delay``-th call, actors and targets.

        The actor step and the polyak updates of the targets follow the critic step.
        """
        args = self.args
        obs, act, rew = batch["obs"], batch["act"], batch["rew"]
        nxt, term = batch["next_obs"], batch["term"]
        n = self.n
        with torch.no_grad():
            a2 = self.actors_t(nxt)
            if args.target_noise > 0:  # TD3's target policy smoothing
                sd = args.target_noise
                a2 = (a2 + (torch.randn_like(a2) * sd).clamp(-2.5 * sd, 2.5 * sd)).clamp(-1, 1)
            if args.twin_critics:  # clipped double-Q: the smaller of the two targets
                next_q = self.critics_t.both(nxt, a2).min(dim=0).values  # (n, B)
            else:
                next_q = self.critics_t(nxt, a2)  # (n, B)
            y = critic_targets(rew.t(), term[None, :], next_q, args.gamma)
        if args.twin_critics:
            loss_c = ((self.critics.both(obs, act) - y) ** 2).mean(dim=2).sum(dim=0)
        else:
            loss_c = ((self.critics(obs, act) - y) ** 2).mean(dim=1)  # each critic's own
        self.opt_c.zero_grad()
        loss_c.sum().backward()
        self.critics.clip_member_grads(args.grad_clip)
        self.opt_c.step()
        self.updates += 1
        stats = {f"critic_loss_{i}": v for i, v in enumerate(loss_c.detach().tolist())}
        if self.updates % args.policy_delay:
            return stats
        mine = self.actors(obs)  # (B, n, 2)
        eye = torch.eye(n, dtype=torch.bool)[:, None, :, None]  # critic i swaps in actor i
        joint = torch.where(eye, mine[None], act[None])  # (n, B, n, 2)
        loss_a = -self.critics(obs, joint).mean(dim=1)
        self.opt_a.zero_grad()
        loss_a.sum().backward()
        self.actors.net.clip_member_grads(args.grad_clip)
        self.opt_a.step()
        polyak_update(self.actors.parameters(), self.actors_t.parameters(), args.tau)
        polyak_update(self.critics.parameters(), self.critics_t.parameters(), args.tau)
        stats.update({f"actor_loss_{i}": v for i, v in enumerate(loss_a.detach().tolist())})
        return stats

    def state(self) -> dict[str, Any]:
        """Everything ``--resume`` needs (the replay buffer is not saved).

        ``actors`` holds one ``make_actor`` state dict per pursuer (what execution loads).
        """
        return {
            "actors": [self.actors.export(i) for i in range(self.n)],
            "networks": {
                "actors": self.actors.state_dict(),
                "critics": self.critics.state_dict(),
                "actors_t": self.actors_t.state_dict(),
                "critics_t": self.critics_t.state_dict(),
                "opt_a": self.opt_a.state_dict(),
                "opt_c": self.opt_c.state_dict(),
            },
            "updates": self.updates,
        }

    def load(self, ck: dict[str, Any]) -> None:
        """Restore from ``state()`` (a checkpoint read by ``agents.learned.read_maddpg``).

        Every network's state dict is checked against this model's (keys, shapes, dtype,
        finite values) first; a mismatch raises CheckpointError naming the file. The
        input-scale buffer saved as ``scale`` by older versions (now ``pre.scale``) is
        renamed on the way in.
        """
        path = ck.get("path", "?")
        nets = ck.get("networks")
        if nets is None:
            raise CheckpointError(
                f"checkpoint {path} has no training state to resume "
                "(made by an older pursuit-train); train afresh"
            )
        if not isinstance(nets, dict):
            raise CheckpointError(f"checkpoint {path}: networks is not a dict")
        modules = {
            "actors": self.actors,
            "critics": self.critics,
            "actors_t": self.actors_t,
            "critics_t": self.critics_t,
        }
        states = {}
        for name, module in modules.items():
            sd = nets.get(name)
            if isinstance(sd, dict) and "scale" in sd and "pre.scale" not in sd:
                sd = {("pre.scale" if k == "scale" else k): v for k, v in sd.items()}
            check_state_dict(sd, module.state_dict(), path, f"networks.{name}")
            states[name] = sd
        for name in ("opt_a", "opt_c"):
            if not isinstance(nets.get(name), dict):
                raise CheckpointError(f"checkpoint {path}: networks.{name} is missing")
            check_finite(nets[name], path, f"networks.{name}")
        updates = ck.get("updates")
        if isinstance(updates, bool) or not isinstance(updates, int) or updates < 0:
            raise CheckpointError(f"checkpoint {path}: updates={updates!r} is not a count")
        for name, module in modules.items():
            module.load_state_dict(states[name])
        try:
            self.opt_a.load_state_dict(nets["opt_a"])
            self.opt_c.load_state_dict(nets["opt_c"])
        except (ValueError, KeyError, TypeError, RuntimeError) as exc:
            raise CheckpointError(
                f"checkpoint {path}: the optimiser state does not fit: {exc}"
            ) from None
        self.updates = updates


def scale_for(env: Any, args: Args) -> np.ndarray | None:
    """The observation scale of this env (None unless ``args.obs_scale``)."""
    return scale_of(env, args) if args.obs_scale else None


def features_for(env: Any, args: Args) -> tuple[int, int] | None:
    """``(n_pursuers, n_obstacle_obs)`` of this env if ``args.range_features``, else None."""
    if not args.range_features:
        return None
    u = env.unwrapped
    return (u.params.n_pursuers, u.config.n_obstacle_obs)


def evaluate(model: MADDPG, args: Args, episodes: int, seed: int) -> dict[str, float]:
    """Success rate and mean capture time [s] of the deterministic actors."""
    return evaluate_policy(model.act, args, episodes, seed)


def save(path: Path, model: MADDPG, args: Args, obs_dim: int, step: int, scale: Any = None) -> None:
    """Write ``maddpg.pt`` (format, config, actors and the resume state) and ``config.json``.

    Only tensors and plain containers (``agents.learned.read_maddpg`` loads them with
    ``weights_only=True``); each file is written atomically (``write_atomic``).
    """
    config = {
        **record_args(args),
        "algo": "maddpg",
        "obs_dim": obs_dim,
        "n_pursuers": args.pursuers,
        "step": step,
    }
    config["obs_scale"] = None if scale is None else [float(x) for x in scale]
    config["features"] = None if model.features is None else list(model.features)
    ck = {"format": FORMAT, "config": config, **model.state(), "step": step}
    write_atomic(path / "maddpg.pt", torch_bytes(ck))
    write_atomic(path / "config.json", json.dumps(config, indent=2).encode())


def seed_everything(seed: int) -> None:
    """Seed Python, numpy and torch; deterministic single-threaded torch."""
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)
    torch.use_deterministic_algorithms(True)
    torch.set_num_threads(1)


def resume_from(model: MADDPG, out: Path, args: Args, obs_dim: int, n: int) -> int:
    """Load ``out/maddpg.pt`` into ``model`` after checking it fits; the step it reached."""
    ck = load_checkpoint(out)
    if ck["config"]["obs_dim"] != obs_dim or ck["config"]["n_pursuers"] != n:
        raise ValueError(f"checkpoint {ck['path']} does not match this env (obs/agents)")
    for key in ("range_features", "twin_critics", "share"):
        if bool(ck["config"].get(key, False)) != getattr(args, key):
            raise ValueError(
                f"checkpoint {ck['path']} was trained with {key}="
                f"{not getattr(args, key)}; resume it with the same --{key.replace('_', '-')} "
                "setting"
            )
    model.load(ck)
    start = ck.get("step")
    if isinstance(start, bool) or not isinstance(start, int) or start < 0:
        raise CheckpointError(f"checkpoint {ck['path']}: step={start!r} is not a count")
    return start


def explore(
    model: MADDPG, o: np.ndarray, step: int, args: Args, rng: np.random.Generator, warm: bool
) -> np.ndarray:
    """The behaviour action ``(n, 2)`` for observations ``o``.

    Uniform until ``learning_starts`` (unless ``warm``: a resumed run), then the actors
    plus Gaussian noise whose std decays linearly over the run.
    """
    n = len(o)
    if step < args.learning_starts and not warm:
        return rng.uniform(-1, 1, (n, 2)).astype(np.float32)
    frac = min(1.0, step / max(1, args.steps))
    sigma = args.noise_start + frac * (args.noise_end - args.noise_start)
    noise = NormalActionNoise(np.zeros(2), np.full(2, sigma))  # public API, same draws
    a = model.act(o) + np.stack([noise() for _ in range(n)])
    return np.clip(a, -1, 1).astype(np.float32)


def train(args: Args, resume: bool = False, progress: bool = True) -> Path:
    """Train; returns the output folder (``maddpg.pt``, ``config.json``, ``curve.csv``).

    ``COMMAND`` (``training.rerun.write_command``) is written first: the command line
    that reruns these settings.
    """
    from stable_baselines3.common.logger import configure
    from tqdm import tqdm

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_command(out, "maddpg", args, CLI_FIELDS)
    seed_everything(args.seed)
    rng = np.random.default_rng(args.seed)
    env = make_env(args)
    start_rng = np.random.default_rng([args.seed, 1])  # hard starts (training only)
    obs, _ = training_reset(env, args.seed, args, start_rng)
    names = list(env.possible_agents)
    n = len(names)
    obs_dim = env.observation_space(names[0]).shape[0]
    scale = scale_for(env, args)
    model = MADDPG(n, obs_dim, args, scale, features_for(env, args))
    start = 0
    if resume and (out / "maddpg.pt").exists():
        start = resume_from(model, out, args, obs_dim, n)
    logger = configure(str(out / "logs"), ["csv", "tensorboard"])
    buf = Buffer(min(args.buffer, max(args.steps, 1)), n, obs_dim)
    curve_path = out / "curve.csv"
    if not resume or not curve_path.exists():
        curve_path.write_text("step,success_rate,capture_time,wall_time\n")
    t0 = time.perf_counter()
    episode = 0
    bar = tqdm(range(start, args.steps), desc="maddpg", unit="step", disable=not progress)
    for step in bar:
        o = np.stack([obs[a] for a in names])
        a = explore(model, o, step, args, rng, warm=resume)
        obs2, rew, term, trunc, _ = env.step({x: a[i] for i, x in enumerate(names)})
        done_term = any(term.values())
        o2 = np.stack([obs2[x] for x in names]) if obs2 else o
        buf.add(o, a, np.array([rew[x] for x in names], np.float32), o2, done_term)
        obs = obs2
        if done_term or any(trunc.values()):
            episode += 1
            obs, _ = training_reset(env, args.seed + 1000 + episode, args, start_rng)
        if len(buf) >= max(args.batch, args.learning_starts) and step % args.train_every == 0:
            stats = model.update(buf.sample(rng, args.batch))
            if model.updates % 200 == 0:
                for k, v in stats.items():
                    logger.record(f"train/{k}", v)
                logger.dump(step)
        if args.eval_every and (step + 1) % args.eval_every == 0:
            ev = evaluate(model, args, args.eval_episodes, seed=10_000)
            with curve_path.open("a") as f:
                f.write(
                    f"{step + 1},{ev['success_rate']},{ev['capture_time']},"
                    f"{time.perf_counter() - t0:.1f}\n"
                )
            logger.record("eval/success_rate", ev["success_rate"])
            logger.record("eval/capture_time", ev["capture_time"])
            logger.dump(step + 1)
            bar.set_postfix(success=ev["success_rate"])
            save(out, model, args, obs_dim, step + 1, scale)
    save(out, model, args, obs_dim, args.steps, scale)
    plot_curve(curve_path, out / "curve.png")
    return out


CLI_FIELDS = cli_fields(Args)
"""Args fields exposed as ``pursuit-train`` flags."""


def parser() -> CliParser:
    """The ``pursuit-train --algo maddpg`` parser (``training.common.trainer_parser``)."""
    return trainer_parser("maddpg", __doc__.splitlines()[0], Args, CLI_FIELDS)


def main(argv: list[str] | None = None) -> int:
    """``pursuit-train --algo maddpg ...``."""
    doc = __doc__.splitlines()[0]
    return run_trainer("maddpg", doc, Args, CLI_FIELDS, train, "maddpg.pt", argv)


if __name__ == "__main__":
    raise SystemExit(main())

__all__ = ["MADDPG", "Args", "LearnedPursuer", "critic_targets", "main", "train"]
