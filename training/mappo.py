"""MAPPO (Yu et al. 2022) for the pursuers of pursuit_env (or its evader), on the batched env.

Reads top to bottom, CleanRL-style: arguments, networks, value normaliser, GAE, the
update, the loop. ``num_envs`` worlds of ``pursuit_env.vector_env`` (the scripted evader
inside) are stepped ``n_steps`` times per rollout; every pursuer's
transitions are samples of one shared policy and one shared value. With ``role="evader"``
the one evader learns instead, against the scripted ``opponent`` pursuers inside the env
(``pursuer_policy=``); what follows holds for it with one agent, and its success is its
escape (``training.common.learner_won``).

* **Actor** (decentralised execution): one network shared by every pursuer, on its own
  observation only: ``agents.networks.make_actor`` (the fixed observation scale, optional
  range features, 64-64 ReLU, tanh) gives the *mean* of a Gaussian with a
  state-independent log-std. Samples are clipped to [-1, 1] for the env and the
  log-probability is the unclipped sample's (as in MAPPO's and CleanRL's continuous
  PPO): no tanh squashing of the samples, so no Jacobian term and no saturated
  ``atanh`` at the action bounds; the tanh on the mean keeps the deterministic action
  (the mean, used at evaluation) inside the bounds, so execution loads the plain
  ``make_actor`` network.
* **Critic** (centralised training): one value network shared by every pursuer on
  MAPPO's *agent-specific global state*: ``venv.state()`` (every robot's position,
  velocity, acceleration and the episode's time fraction, scaled to order one)
  concatenated with the pursuer's own scaled observation (its offsets to the evader,
  the teammates and the nearest obstacle points, which the global state lacks). The
  own observation already says which pursuer it is (its own position and velocity
  appear in it and in the state), so no one-hot index is added.
* **Targets**: GAE(lambda) per pursuer on its own reward. A termination masks the
  bootstrap; a truncation (the episode's time limit) bootstraps from the value of the
  final observation and the final state (``infos["final_observation"]``,
  ``infos["final_state"]``) rather than from the next episode's first one (``gae``).
* **Update**: clipped surrogate (0.2), clipped value loss (0.2, in normalised units, the
  larger of clipped and unclipped squared errors), value normalisation (running mean
  and variance of the returns with debiasing, MAPPO's "ValueNorm", not PopArt),
  advantage normalisation over the whole batch, entropy bonus, gradient-norm clipping,
  separate Adam optimisers for actor and critic, ``epochs`` passes of ``minibatches``
  minibatches over each rollout.

* **Shield in the loop** (``--shield-in-loop``, off by default): the env steps the
  sampled actions after ``agents.shield`` has kept each one's target in the pursuer's
  safety cell (``TrainingShield``: the shield's own ``shield_action`` on
  ``BECBVC.safety_cell`` of ``venv.view(k, agent)``, as ``ShieldedPolicy`` at
  evaluation). The shield counts as part of the env: PPO's ratio and log-probability
  are the sampled action's; ``--shield-penalty`` charges each pursuer per step for the
  size of the correction. The checkpoint's actor is the bare policy either way.

Which of the paper's implementation details are followed (docs/learned.md, "MAPPO"):
value normalisation (yes), agent-specific global state (yes: state + own observation),
few epochs and 1-2 minibatches (yes: 5 and 2 by default), PPO clip 0.2 (yes), large
batches (yes: 128 worlds x 64 steps x 3 pursuers = 24,576 samples), orthogonal
initialisation (yes), death masking (not needed: agents never die mid-episode). Not
followed: the Huber value loss (plain squared error here), recurrent policies (the
observation carries the velocities), the value normaliser updated once per rollout
rather than per minibatch, and CleanRL's gradient clip 0.5 instead of MAPPO's 10.

Seeded in numpy, torch and the env (world k of the first rollout is seeded ``seed +
k``), so the same seed gives the same updates. Checkpoint folder: ``mappo.pt``
(``agents.mappo_policy``: format ``pursuit-mappo-1``, the config, the actor and the full
resume state, written atomically), ``config.json``, ``curve.csv`` / ``curve.png``
(periodic strict success rate on held-out seeds against env steps and wall time),
``logs/`` (stable-baselines3's logger: CSV and TensorBoard), and ``COMMAND`` (the command
line that reruns it, ``training.rerun``).
"""

from __future__ import annotations

import functools
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

import pursuit_env
from agents.becbvc import BECBVC
from agents.checkpoints import CheckpointError, check_finite, check_state_dict, torch_bytes
from agents.mappo_policy import MAPPO_FILE, MAPPO_FORMAT, MAPPOPursuer, read_mappo
from agents.networks import forward_rows, make_actor, n_range_features, range_features
from agents.shield import shield_action
from pursuit_env.checks import CliParser
from pursuit_env.files import write_atomic
from pursuit_env.single import ROLES
from training.common import (
    MADDPG_ENV_FIELDS,
    EnvArgs,
    check_unused,
    cli_fields,
    env_kwargs,
    learner_won,
    make_env,
    plot_curve,
    record_args,
    run_trainer,
    scale_of,
    trainer_parser,
)
from training.common import evaluate as evaluate_policy
from training.rerun import write_command


@dataclass
class MAPPOArgs(EnvArgs):
    """MAPPO settings (each is a ``pursuit-train --algo mappo`` flag)."""

    steps: int = 5_000_000
    out: str = "runs/mappo"
    eval_every: int = 250_000
    eval_episodes: int = 20
    num_envs: int = 128
    """Worlds of the batched env stepped together, a count."""
    env_workers: int = 1
    """Processes stepping those worlds (``vector_env(workers=)``): 1 steps them in the
    trainer's process; 2 splits them with one worker process, so both cores of a 2-core
    machine step worlds. The results are the same bit for bit; only the speed changes."""
    n_steps: int = 64
    """Env steps per world per rollout (a rollout is ``num_envs * n_steps`` env steps)."""
    epochs: int = 5
    """Passes over each rollout, a count."""
    minibatches: int = 2
    """Minibatches per pass, a count."""
    lr: float = 5e-4
    """Actor learning rate (Adam's step size; unitless)."""
    critic_lr: float = 5e-4
    """Critic learning rate (Adam's step size; unitless)."""
    gamma: float = 0.99
    """Discount factor per env step (unitless, in [0, 1])."""
    gae_lambda: float = 0.95
    """GAE's lambda (unitless, in [0, 1])."""
    clip: float = 0.2
    """PPO's ratio clip (unitless)."""
    value_clip: float = 0.2
    """Clip of the value change per update, in normalised return units (0: no clip)."""
    ent_coef: float = 0.0
    """Weight of the entropy bonus in the actor's loss (unitless)."""
    vf_coef: float = 1.0
    """Weight of the value loss in the critic's loss (unitless)."""
    max_grad_norm: float = 0.5
    """Largest gradient norm of actor and critic per minibatch (unitless)."""
    hidden: int = 64
    """Actor hidden width (two layers) [units]."""
    critic_hidden: int = 128
    """Critic hidden width (two layers) [units]."""
    log_std_init: float = -0.5
    """Initial log standard deviation of the actions, in log action units (std 0.61)."""
    value_norm: bool = True
    """Normalise the value targets by running return statistics (MAPPO's ValueNorm)."""
    range_features: bool = False
    """Hand actor and critic each offset's range and closing speed
    (``agents.learned.range_features``) beside the observation."""
    shield_in_loop: bool = False
    """Step the training env with the shielded actions (``agents.shield``, as
    ``ShieldedPolicy``); the PPO ratio keeps the sampled ones (``TrainingShield``)."""
    shield_penalty: float = 0.0
    """With ``shield_in_loop``: each pursuer's penalty per step per unit of the shield's
    correction (the distance between the sampled and the executed action on the unit
    disk, 0..2), so that the bare policy learns to need no correction."""
    role: str = "pursuer"
    """Which side learns: ``pursuer`` (every pursuer, against the scripted ``evader``) or
    ``evader`` (one evader, against the scripted ``opponent`` pursuers)."""
    opponent: str = "becbvc"
    """With ``role`` evader: the pursuers' policy, a registered name (``becbvc``, ``sh``,
    ``am``, ``oavc``, ``direct``, a learned one with its checkpoint, ``mappo-shield``, ...)."""
    opponent_checkpoint: str = ""
    """With ``role`` evader and a learned ``opponent`` (``mappo``, ``mappo-shield``, ...): the
    pursuers' checkpoint (a training folder or file; empty: the method's default one)."""
    evader_checkpoint: str = ""
    """With ``role`` pursuer: a learned evader's checkpoint (a training folder or file of
    ``--role evader``); the evader runs it instead of ``evader`` (empty: ``evader``)."""
    init_from: str = ""
    """A MAPPO training folder (or its ``mappo.pt``) this run starts from: its actor,
    critic, log-std, value statistics and optimiser state, with a fresh step count and
    folder (empty: fresh networks). Its role and sizes must be this run's."""
    self_play: int = 0
    """Rounds of self-play (0: none): each round trains the pursuers against the latest
    evader, then a learned evader against those pursuers (``training.selfplay``)."""


# ------------------------------------------------------------------ networks
def state_scale(n_pursuers: int, state_dim: int, speed: float, accel: float) -> np.ndarray:
    """Factors bringing ``state()`` to order one: 10 m, ``speed`` [m/s], ``accel`` [m/s^2].

    ``state()`` is every robot's position (relative to the spawn box centre) [m], its
    velocity, its acceleration, the moving obstacles' offsets [m] and time / max_time.
    """
    m = 2 * (n_pursuers + 1)
    s = np.empty(state_dim, np.float32)
    s[:m] = 0.1
    s[m : 2 * m] = 1.0 / speed
    s[2 * m : 3 * m] = 1.0 / accel
    s[3 * m : -1] = 0.1
    s[-1] = 1.0
    return s


def orthogonal_init(net: nn.Module, last_gain: float) -> None:
    """Orthogonal weights (gain sqrt 2; the last Linear ``last_gain``), zero biases."""
    linears = [m for m in net.modules() if isinstance(m, nn.Linear)]
    for k, lin in enumerate(linears):
        nn.init.orthogonal_(lin.weight, last_gain if k == len(linears) - 1 else math.sqrt(2))
        nn.init.zeros_(lin.bias)


class Critic(nn.Module):
    """V(state, own observation): one value network for every pursuer.

    The inputs are scaled by fixed buffers; with ``features`` the scaled observation is
    extended by ``range_features``. Two ReLU hidden layers, one output.
    """

    def __init__(
        self,
        obs_dim: int,
        state_dim: int,
        hidden: int,
        obs_scale: np.ndarray,
        s_scale: np.ndarray,
        features: tuple[int, int] | None = None,
    ) -> None:
        """Build the network (call after seeding torch)."""
        super().__init__()
        self.register_buffer("obs_scale", torch.as_tensor(np.asarray(obs_scale, np.float32)))
        self.register_buffer("state_scale", torch.as_tensor(np.asarray(s_scale, np.float32)))
        self.feats = None if features is None else range_features(*features)
        width = state_dim + obs_dim + (0 if features is None else n_range_features(*features))
        self.net = nn.Sequential(
            nn.Linear(width, hidden),
            nn.ReLU(),
            nn.Linear(hidden, hidden),
            nn.ReLU(),
            nn.Linear(hidden, 1),
        )
        orthogonal_init(self.net, 1.0)

    def forward(self, state: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
        """``state`` (B, state_dim), ``obs`` (B, obs_dim) raw -> values (B,)."""
        o = obs * self.obs_scale
        if self.feats is not None:
            o = self.feats(o)
        return self.net(torch.cat([state * self.state_scale, o], dim=-1))[..., 0]


class ValueNorm(nn.Module):
    """Running mean and variance of the value targets, debiased (MAPPO's ValueNorm).

    After each ``update(x)``: ``m = beta m + (1 - beta) mean(x)``, the same for the mean
    square and for the debiasing weight ``w`` (from 0 towards 1); the statistics are
    ``m / w`` and ``m2 / w - (m / w)^2`` (at least ``1e-2``). Buffers only (saved with
    the training state).
    """

    def __init__(self, beta: float = 0.99999, enabled: bool = True) -> None:
        """``enabled=False``: the identity (no normalisation)."""
        super().__init__()
        self.beta, self.enabled = beta, enabled
        for name in ("mean", "mean_sq", "debias"):
            self.register_buffer(name, torch.zeros((), dtype=torch.float64))

    def update(self, x: torch.Tensor) -> None:
        """Fold a batch of targets into the running statistics."""
        if not self.enabled:
            return
        x = x.detach().double()
        b = self.beta
        self.mean.mul_(b).add_((1 - b) * x.mean())
        self.mean_sq.mul_(b).add_((1 - b) * (x * x).mean())
        self.debias.mul_(b).add_(1 - b)

    def stats(self) -> tuple[torch.Tensor, torch.Tensor]:
        """The debiased mean and standard deviation."""
        w = self.debias.clamp(min=1e-5)
        mean = self.mean / w
        var = (self.mean_sq / w - mean * mean).clamp(min=1e-2)
        return mean, var.sqrt()

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        """Targets in the critic's units."""
        if not self.enabled:
            return x
        mean, std = self.stats()
        return ((x - mean) / std).to(x.dtype)

    def denormalize(self, x: torch.Tensor) -> torch.Tensor:
        """The critic's outputs in return units."""
        if not self.enabled:
            return x
        mean, std = self.stats()
        return (x * std + mean).to(x.dtype)


def gae(
    rewards: torch.Tensor,
    values: torch.Tensor,
    next_values: torch.Tensor,
    terminated: torch.Tensor,
    ended: torch.Tensor,
    gamma: float,
    lam: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """GAE(lambda) advantages and the value targets (advantage + value), all (T, ...).

    ``next_values[t]`` is the value of the state step t reached: V(s_{t+1}) within an
    episode, the value of the final observation and state where step t ended it (the
    next row then belongs to a new episode), V of the last observation at the rollout's
    end. ``terminated[t]`` masks that bootstrap (a capture, an escape, a contact);
    ``ended[t]`` (terminated or truncated) cuts the recursion. A truncation therefore
    bootstraps: ``delta = r + gamma V(final) - V``.
    """
    adv = torch.zeros_like(rewards)
    last = torch.zeros_like(rewards[0])
    for t in range(rewards.shape[0] - 1, -1, -1):
        delta = rewards[t] + gamma * (1.0 - terminated[t]) * next_values[t] - values[t]
        last = delta + gamma * lam * (1.0 - ended[t]) * last
        adv[t] = last
    return adv, adv + values


def bootstrap_values(
    values: np.ndarray, last: np.ndarray, final: np.ndarray, ended: np.ndarray
) -> np.ndarray:
    """``gae``'s ``next_values`` for a rollout (T, ...): the value each step reached.

    ``values[t + 1]`` within an episode, ``last`` (the value of the observation after
    the rollout's last step) for the last step, and ``final[t]`` (the value of the final
    observation and state) where step t ended an episode (``ended[t]`` nonzero; the
    autoreset put the next episode's first observation in row t + 1).
    """
    nxt = np.concatenate([values[1:], last[None]], axis=0)
    return np.where(ended > 0, final, nxt)


class MAPPO:
    """MAPPO's learner: the shared actor, the critic, the value normaliser, two Adams.

    The actor is ``make_actor``'s network (the Gaussian's mean) and a state-independent
    log-std; the critic is ``Critic`` on (state, own observation).
    """

    def __init__(
        self,
        obs_dim: int,
        state_dim: int,
        args: MAPPOArgs,
        obs_scale: np.ndarray,
        s_scale: np.ndarray,
        features: tuple[int, int] | None = None,
    ) -> None:
        """Build the networks (call after seeding torch)."""
        self.args = args
        self.obs_dim, self.state_dim = obs_dim, state_dim
        self.features = features
        self.actor = make_actor(obs_dim, args.hidden, obs_scale, features)
        orthogonal_init(self.actor, 0.01)
        self.log_std = nn.Parameter(torch.full((2,), float(args.log_std_init)))
        self.critic = Critic(obs_dim, state_dim, args.critic_hidden, obs_scale, s_scale, features)
        self.value_norm = ValueNorm(enabled=args.value_norm)
        self.actor_params = [*self.actor.parameters(), self.log_std]
        self.opt_actor = torch.optim.Adam(self.actor_params, lr=args.lr, eps=1e-5)
        self.opt_critic = torch.optim.Adam(self.critic.parameters(), lr=args.critic_lr, eps=1e-5)
        self.updates = 0

    def act(self, obs: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sample actions for observations ``(B, D)`` and agent states ``(B, S)``.

        Returns the raw samples ``(B, 2)`` (the env gets them clipped to [-1, 1]), their
        log-probabilities ``(B,)`` and the critic's (normalised) values ``(B,)``.
        """
        with torch.no_grad():
            o = torch.as_tensor(obs)
            mean = self.actor(o)
            a = mean + torch.randn_like(mean) * self.log_std.exp()
            logp = torch.distributions.Normal(mean, self.log_std.exp()).log_prob(a).sum(-1)
            v = self.critic(torch.as_tensor(state), o)
        return a.numpy(), logp.numpy(), v.numpy()

    def value(self, obs: np.ndarray, state: np.ndarray) -> np.ndarray:
        """The critic's value in return units (denormalised) for ``(B, D)``, ``(B, S)``."""
        with torch.no_grad():
            v = self.critic(torch.as_tensor(state), torch.as_tensor(obs))
            return self.value_norm.denormalize(v).numpy()

    def mean_action(self, obs: np.ndarray) -> np.ndarray:
        """The deterministic action (the policy's mean) for observations ``(n, D)``.

        Computed as the checkpoint's policy acts (``forward_rows``), so a training run's
        evaluations are the numbers ``make_policy("mappo", checkpoint=...)`` gives.
        """
        with torch.no_grad():
            return forward_rows(self.actor, torch.as_tensor(np.asarray(obs, np.float32))).numpy()

    def update(self, batch: dict[str, torch.Tensor], rng: np.random.Generator) -> dict[str, float]:
        """``epochs`` passes of ``minibatches`` PPO steps over one rollout's flat batch.

        ``batch``: obs (B, D), state (B, S), act (B, 2), logp (B,), value (B,) the old
        normalised values, adv (B,) and ret (B,) in return units.
        """
        args = self.args
        self.value_norm.update(batch["ret"])
        ret_n = self.value_norm.normalize(batch["ret"])
        adv = batch["adv"]
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        size = adv.shape[0]
        mb = max(1, size // args.minibatches)
        stats: dict[str, list[float]] = {
            k: [] for k in ("pg_loss", "v_loss", "entropy", "approx_kl", "clipfrac")
        }
        for _ in range(args.epochs):
            perm = torch.as_tensor(rng.permutation(size))
            for k in range(args.minibatches):
                idx = perm[k * mb : (k + 1) * mb] if k < args.minibatches - 1 else perm[k * mb :]
                obs, state = batch["obs"][idx], batch["state"][idx]
                std = self.log_std.exp()
                dist = torch.distributions.Normal(self.actor(obs), std)
                logp = dist.log_prob(batch["act"][idx]).sum(-1)
                log_ratio = logp - batch["logp"][idx]
                ratio = log_ratio.exp()
                a = adv[idx]
                pg = -torch.min(ratio * a, ratio.clamp(1 - args.clip, 1 + args.clip) * a).mean()
                entropy = dist.entropy().sum(-1).mean()
                self.opt_actor.zero_grad()
                (pg - args.ent_coef * entropy).backward()
                nn.utils.clip_grad_norm_(self.actor_params, args.max_grad_norm)
                self.opt_actor.step()
                v = self.critic(state, obs)
                target, old = ret_n[idx], batch["value"][idx]
                err = (v - target) ** 2
                if args.value_clip > 0:
                    v_c = old + (v - old).clamp(-args.value_clip, args.value_clip)
                    err = torch.max(err, (v_c - target) ** 2)
                v_loss = 0.5 * err.mean()
                self.opt_critic.zero_grad()
                (args.vf_coef * v_loss).backward()
                nn.utils.clip_grad_norm_(self.critic.parameters(), args.max_grad_norm)
                self.opt_critic.step()
                with torch.no_grad():
                    stats["pg_loss"].append(float(pg))
                    stats["v_loss"].append(float(v_loss))
                    stats["entropy"].append(float(entropy))
                    stats["approx_kl"].append(float(((ratio - 1) - log_ratio).mean()))
                    stats["clipfrac"].append(float(((ratio - 1).abs() > args.clip).float().mean()))
        self.updates += 1
        out = {k: float(np.mean(v)) for k, v in stats.items()}
        out["std"] = float(self.log_std.detach().exp().mean())
        return out

    # ------------------------------------------------------------------ checkpoints
    def state(self) -> dict[str, Any]:
        """The actor (what execution loads) and everything ``--resume`` needs."""
        return {
            "actor": {k: v.detach().clone() for k, v in self.actor.state_dict().items()},
            "networks": {
                "log_std": self.log_std.detach().clone(),
                "critic": self.critic.state_dict(),
                "value_norm": self.value_norm.state_dict(),
                "opt_actor": self.opt_actor.state_dict(),
                "opt_critic": self.opt_critic.state_dict(),
            },
            "updates": self.updates,
        }

    def load(self, ck: dict[str, Any]) -> None:
        """Restore from ``state()`` (a checkpoint read by ``read_mappo``, actor checked).

        The critic's and the value normaliser's state dicts are checked against this
        model's (keys, shapes, dtype, finite values), the log-std's shape and the
        optimisers' values too; a mismatch raises CheckpointError naming the file, and
        nothing is loaded.
        """
        path = ck.get("path", "?")
        nets = ck.get("networks")
        if not isinstance(nets, dict):
            raise CheckpointError(f"checkpoint {path} has no training state to resume")
        check_state_dict(nets.get("critic"), self.critic.state_dict(), path, "networks.critic")
        check_state_dict(
            nets.get("value_norm"), self.value_norm.state_dict(), path, "networks.value_norm"
        )
        check_state_dict(
            {"log_std": nets.get("log_std")}, {"log_std": self.log_std.detach()}, path, "networks"
        )
        for name in ("opt_actor", "opt_critic"):
            if not isinstance(nets.get(name), dict):
                raise CheckpointError(f"checkpoint {path}: networks.{name} is missing")
            check_finite(nets[name], path, f"networks.{name}")
        updates = ck.get("updates")
        if isinstance(updates, bool) or not isinstance(updates, int) or updates < 0:
            raise CheckpointError(f"checkpoint {path}: updates={updates!r} is not a count")
        saved = (
            self.actor.state_dict(),
            self.critic.state_dict(),
            self.value_norm.state_dict(),
            self.log_std.detach().clone(),
            self.opt_actor.state_dict(),
            self.opt_critic.state_dict(),
        )
        try:
            self.actor.load_state_dict(ck["actor"])
            self.critic.load_state_dict(nets["critic"])
            self.value_norm.load_state_dict(nets["value_norm"])
            with torch.no_grad():
                self.log_std.copy_(nets["log_std"])
            self.opt_actor.load_state_dict(nets["opt_actor"])
            self.opt_critic.load_state_dict(nets["opt_critic"])
        except (ValueError, KeyError, TypeError, RuntimeError) as exc:
            self.actor.load_state_dict(saved[0])
            self.critic.load_state_dict(saved[1])
            self.value_norm.load_state_dict(saved[2])
            with torch.no_grad():
                self.log_std.copy_(saved[3])
            self.opt_actor.load_state_dict(saved[4])
            self.opt_critic.load_state_dict(saved[5])
            raise CheckpointError(
                f"checkpoint {path}: the training state does not fit: {exc}"
            ) from None
        self.updates = updates


# ------------------------------------------------------------------ the loop
def check_args(args: MAPPOArgs) -> None:
    """ValueError naming the first setting out of range (before anything is written)."""
    check_unused(args, MADDPG_ENV_FIELDS)  # hard starts need a per-world reset with options
    for name in (
        "num_envs", "env_workers", "n_steps", "epochs", "minibatches", "hidden", "critic_hidden"
    ):  # fmt: skip
        v = getattr(args, name)
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
    if args.env_workers > args.num_envs:
        raise ValueError(
            f"env_workers={args.env_workers} exceeds num_envs={args.num_envs} (a worker "
            "steps at least one world)"
        )
    learners = 1 if args.role == "evader" else args.pursuers
    if args.minibatches > args.num_envs * args.n_steps * learners:
        raise ValueError(
            f"minibatches={args.minibatches} exceeds the rollout's "
            f"{args.num_envs * args.n_steps * learners} samples"
        )
    for name in ("lr", "critic_lr", "clip", "max_grad_norm"):
        v = getattr(args, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
    for name in ("gamma", "gae_lambda"):
        v = getattr(args, name)
        if not (isinstance(v, (int, float)) and 0 <= v <= 1):
            raise ValueError(f"{name} must be in [0, 1], got {v!r}")
    for name in ("value_clip", "ent_coef", "vf_coef", "shield_penalty"):
        v = getattr(args, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
    if not isinstance(args.shield_in_loop, bool):
        raise ValueError(f"shield_in_loop must be True or False, got {args.shield_in_loop!r}")
    if args.shield_penalty and not args.shield_in_loop:
        raise ValueError(
            f"shield_penalty={args.shield_penalty!r} needs shield_in_loop (no shield, no correction)"
        )
    if not math.isfinite(args.log_std_init):
        raise ValueError(f"log_std_init must be finite, got {args.log_std_init!r}")
    if args.role not in ROLES:
        raise ValueError(f"role must be one of {list(ROLES)}, got {args.role!r}")
    if args.role == "evader":
        if args.shield_in_loop:
            raise ValueError(
                "shield_in_loop shields pursuers; with role='evader' they are scripted"
            )
        if args.body_margin:
            raise ValueError(
                f"body_margin={args.body_margin!r} grows the learning pursuers' bodies; "
                "with role='evader' they are scripted"
            )
        if not isinstance(args.opponent, str) or not args.opponent:
            raise ValueError(f"opponent must be a registered policy name, got {args.opponent!r}")
        if args.evader_checkpoint:
            raise ValueError(
                f"evader_checkpoint={args.evader_checkpoint!r} is the pursuers' opponent; "
                "with role='evader' the evader learns (the pursuers' is opponent_checkpoint)"
            )
    elif args.opponent_checkpoint:
        raise ValueError(
            f"opponent_checkpoint={args.opponent_checkpoint!r} runs scripted pursuers; it "
            "needs role='evader' (pursuers learning against a learned evader: "
            "evader_checkpoint)"
        )
    if (
        isinstance(args.self_play, bool)
        or not isinstance(args.self_play, int)
        or args.self_play < 0
    ):
        raise ValueError(f"self_play must be a number of rounds >= 0, got {args.self_play!r}")


def make_vec_env(args: MAPPOArgs) -> Any:
    """The training env: ``num_envs`` worlds of ``env_kwargs(args)`` (the other side scripted).

    A ValueError of the env (an unknown ``opponent``, a learned one without its checkpoint)
    is raised naming the flag.
    """
    try:
        return pursuit_env.vector_env(
            num_envs=args.num_envs, workers=args.env_workers, **env_kwargs(args)
        )
    except ValueError as exc:
        if args.role == "evader" and "pursuer_policy" in str(exc):
            raise ValueError(f"opponent={args.opponent!r}: {exc}") from None
        raise


def features_for(venv: Any, args: MAPPOArgs) -> tuple[int, int] | None:
    """``(n_pursuers, n_obstacle_obs)`` if ``args.range_features``, else None."""
    if not args.range_features:
        return None
    return (int(venv.n_pursuers), int(venv.config.n_obstacle_obs))


def evaluate(model: MAPPO, args: MAPPOArgs, episodes: int, seed: int) -> dict[str, float]:
    """Strict success rate and mean capture time [s] of the mean actions."""
    return evaluate_policy(model.mean_action, args, episodes, seed)


def save(path: Path, model: MAPPO, config: dict[str, Any], step: int, wall: float) -> None:
    """Write ``mappo.pt`` and ``config.json`` atomically (tensors and plain data only)."""
    config = {**config, "step": step}
    ck = {"format": MAPPO_FORMAT, "config": config, **model.state(), "step": step}
    ck["wall_time"] = float(wall)
    write_atomic(path / MAPPO_FILE, torch_bytes(ck))
    write_atomic(path / "config.json", json.dumps(config, indent=2).encode())


def _stack(per_agent: dict[str, np.ndarray], names: list[str]) -> np.ndarray:
    return np.stack([per_agent[a] for a in names], axis=1)


def load_checked(
    model: MAPPO, ck_path: str | Path, config: dict[str, Any], args: MAPPOArgs, how: str
) -> dict[str, Any]:
    """Load the checkpoint ``ck_path`` into ``model`` after checking it fits ``config``.

    The role, observation and state sizes, team size, widths and range-feature setting
    must be this run's, else a ValueError naming the file, the setting and ``how`` to
    use it ("resume" or "start from"); nothing is loaded then. Returns the checkpoint.
    """
    ck = read_mappo(ck_path)
    cfg = ck["config"]
    if cfg.get("role", "pursuer") != config["role"]:
        raise ValueError(
            f"checkpoint {ck['path']} trained role={cfg.get('role', 'pursuer')!r}, this run "
            f"{config['role']!r}; {how} it with the same role"
        )
    keys = ["obs_dim", "state_dim", "n_pursuers", "hidden", "critic_hidden"]
    if how != "resume":  # the scales (obstacle_length, speeds) are the actor's buffers
        keys += ["obs_scale", "state_scale"]
    for key in keys:
        if cfg.get(key) != config[key]:
            raise ValueError(
                f"checkpoint {ck['path']} has {key}={cfg.get(key)!r}, this run "
                f"{config[key]!r}; {how} it with the same settings"
            )
    if cfg.get("features") != config["features"]:
        raise ValueError(
            f"checkpoint {ck['path']} was trained with range_features="
            f"{not args.range_features}; {how} it with the same setting"
        )
    model.load(ck)
    return ck


def resume_from(model: MAPPO, ck_path: Path, config: dict[str, Any], args: MAPPOArgs) -> tuple:
    """Load ``ck_path`` into ``model`` after checking it fits ``config`` (``load_checked``).

    Returns ``(step, wall_time [s])`` the checkpoint had reached.
    """
    ck = load_checked(model, ck_path, config, args, "resume")
    start, wall0 = ck.get("step"), ck.get("wall_time", 0.0)
    if isinstance(start, bool) or not isinstance(start, int) or start < 0:
        raise CheckpointError(f"checkpoint {ck['path']}: step={start!r} is not a count")
    if not isinstance(wall0, float) or not math.isfinite(wall0):
        raise CheckpointError(f"checkpoint {ck['path']}: wall_time={wall0!r} is not a time")
    return start, wall0


SHIELD_MARGIN = 1e-3
"""The buffer [m] of the training shield's cells: ``ShieldedPolicy``'s default margin, so
training steps as the shielded pursuer acts at evaluation (``make_policy(shield=True)``)."""


class TrainingShield:
    """``agents.shield`` inside the training loop: every world's pursuers stay in their cells.

    Each step, for world k and pursuer i, the action the env would get (the clipped
    sample, float32) goes through the shield's own code on ``venv.view(k, agent)``:
    ``shield_action(view, a, BECBVC.safety_cell(view))``, exactly what
    ``ShieldedPolicy.act`` does to a learned pursuer's action at evaluation.

    Which action PPO learns from: the *sampled* one. The shield is a deterministic
    function of the state and the sampled action, so it is part of the environment's
    transition; the ratio pi_new(a) / pi_old(a) of the sampled ``a`` stays an unbiased
    importance weight. The executed action is no sample of the policy (it piles up on
    the cell's boundary), so its log-probability would not be. ``shield_penalty``
    charges each pursuer for the size of the correction, which the bare policy can
    learn to avoid.
    """

    def __init__(self) -> None:
        """One cell builder for every world (it keeps no state between calls)."""
        self.cells = cell_builder()
        self.changed = 0
        self.decisions = 0

    def __call__(
        self, venv: Any, names: list[str], actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The executed actions ``(N, n, 2)`` float32 and each correction's size ``(N, n)``.

        ``actions``: ``(N, n, 2)``, the commands the env would get, for the worlds' current
        views (before the step). The size is ``|unit_disk(out) - unit_disk(actions)|``.
        """
        a = np.asarray(actions, dtype=np.float32)
        # run where the worlds are (each shard of a split env on its own worlds)
        rows = venv.map_worlds(functools.partial(shield_world, names=tuple(names)), list(a))
        out = np.asarray(rows, dtype=np.float32).reshape(a.shape)
        corr = np.hypot(*(_on_disk(out) - _on_disk(a)).transpose(2, 0, 1))
        self.changed += int(np.count_nonzero((out != a).any(axis=-1)))
        self.decisions += a.shape[0] * a.shape[1]
        return out, corr


_CELLS: dict[str, BECBVC] = {}


def cell_builder() -> BECBVC:
    """The training shield's cell builder, one per process (it keeps no state between calls)."""
    cells = _CELLS.get("cells")
    if cells is None:
        cells = _CELLS["cells"] = BECBVC(margin=SHIELD_MARGIN, record_trace=False)
    return cells


def shield_world(view_of: Any, actions: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    """``(n, 2)``: one world's actions ``(n, 2)`` of pursuers ``names`` through the shield.

    ``view_of(agent)`` is the world's view of ``agent`` (``map_worlds``); each action goes
    through ``shield_action(view, a, BECBVC(margin=SHIELD_MARGIN).safety_cell(view))``.
    """
    cells = cell_builder()
    out = np.array(actions, dtype=np.float32)
    for i, name in enumerate(names):
        view = view_of(name)
        out[i] = shield_action(view, out[i], cells.safety_cell(view))
    return out


def _on_disk(u: np.ndarray) -> np.ndarray:
    """``(..., 2)`` commands scaled onto the unit disk where longer (as the env does)."""
    u = u.astype(np.float64)
    nrm = np.hypot(u[..., 0], u[..., 1])[..., None]
    return np.where(nrm > 1.0, u / np.maximum(nrm, 1.0), u)


class Rollout:
    """``n_steps`` steps of ``num_envs`` worlds: the arrays one update learns from."""

    def __init__(self, horizon: int, big_n: int, n: int, obs_dim: int, state_dim: int) -> None:
        """Allocate the buffers (time, world, pursuer, ...)."""
        self.obs = np.zeros((horizon, big_n, n, obs_dim), np.float32)
        self.state = np.zeros((horizon, big_n, state_dim), np.float32)
        self.act = np.zeros((horizon, big_n, n, 2), np.float32)
        self.logp = np.zeros((horizon, big_n, n), np.float32)
        self.val = np.zeros((horizon, big_n, n), np.float32)
        self.rew = np.zeros((horizon, big_n, n), np.float32)
        self.term = np.zeros((horizon, big_n, 1), np.float32)
        self.end = np.zeros((horizon, big_n, 1), np.float32)
        self.final = np.zeros((horizon, big_n, n), np.float32)  # V(final) of truncated rows
        self.episodes = self.wins = 0
        self.shield: TrainingShield | None = None
        """Set by ``train`` with ``shield_in_loop``: the env then steps the shielded actions."""
        self.penalty = 0.0
        """Reward per unit of the shield's correction (``shield_penalty``)."""
        self.won: Any = pursuit_env.is_success
        """Whether an episode's last infos are a win of the learning side (``learner_won``)."""

    def collect(
        self, model: MAPPO, venv: Any, names: list[str], obs: dict, state: np.ndarray
    ) -> tuple[dict, np.ndarray]:
        """Step ``venv`` with the policy's samples; returns the last observations, state.

        With ``self.shield`` the env gets the shielded samples and each pursuer's reward
        is reduced by ``penalty`` times its correction's size; ``act`` keeps the samples.
        """
        horizon, big_n, n, obs_dim = self.obs.shape
        state_dim = self.state.shape[-1]
        for t in range(horizon):
            o = _stack(obs, names)
            s = np.repeat(state[:, None, :], n, axis=1)
            a, logp, v = model.act(o.reshape(-1, obs_dim), s.reshape(-1, state_dim))
            self.obs[t], self.state[t] = o, state
            self.act[t] = a.reshape(big_n, n, 2)
            self.logp[t], self.val[t] = logp.reshape(big_n, n), v.reshape(big_n, n)
            env_a = np.clip(a, -1.0, 1.0).reshape(big_n, n, 2)
            corr = None
            if self.shield is not None:
                env_a, corr = self.shield(venv, names, env_a)
            obs, rew, term, trunc, infos = venv.step({x: env_a[:, i] for i, x in enumerate(names)})
            te, tr = term[names[0]], trunc[names[0]]
            self.rew[t] = _stack(rew, names)
            if corr is not None and self.penalty:
                self.rew[t] -= np.float32(self.penalty) * corr.astype(np.float32)
            self.term[t, :, 0], self.end[t, :, 0] = te, te | tr
            self.final[t] = 0.0
            cut = np.flatnonzero(tr & ~te)
            if len(cut):  # the time limit: bootstrap from the final observation and state
                fo = _stack(infos["final_observation"], names)[cut]
                fs = np.repeat(infos["final_state"][cut][:, None, :], n, axis=1)
                vf = model.value(fo.reshape(-1, obs_dim), fs.reshape(-1, state_dim))
                self.final[t, cut] = vf.reshape(len(cut), n)
            for k in np.flatnonzero(te | tr).tolist():
                self.episodes += 1
                self.wins += self.won({key: infos[key][k] for key in pursuit_env.INFO_KEYS})
            state = venv.state()
        return obs, state

    def batch(
        self, model: MAPPO, names: list[str], obs: dict, state: np.ndarray, args: MAPPOArgs
    ) -> dict[str, torch.Tensor]:
        """The update's flat batch with GAE advantages and returns.

        Targets bootstrap from V(s_{t+1}) within an episode, V(final) where it was
        truncated, and V(last) at the rollout's end; terminations bootstrap nothing.
        """
        _, _, n, obs_dim = self.obs.shape
        big_n = self.obs.shape[1]
        state_dim = self.state.shape[-1]
        last_o = _stack(obs, names).reshape(-1, obs_dim)
        last_s = np.repeat(state[:, None, :], n, axis=1).reshape(-1, state_dim)
        last_v = model.value(last_o, last_s).reshape(big_n, n)
        values = model.value_norm.denormalize(torch.as_tensor(self.val)).numpy()
        nxt = bootstrap_values(values, last_v, self.final, self.end)
        adv, ret = gae(
            torch.as_tensor(self.rew),
            torch.as_tensor(values),
            torch.as_tensor(nxt),
            torch.as_tensor(self.term),
            torch.as_tensor(self.end),
            args.gamma,
            args.gae_lambda,
        )
        return {
            "obs": torch.as_tensor(self.obs.reshape(-1, obs_dim)),
            "state": torch.as_tensor(
                np.repeat(self.state[:, :, None, :], n, axis=2).reshape(-1, state_dim)
            ),
            "act": torch.as_tensor(self.act.reshape(-1, 2)),
            "logp": torch.as_tensor(self.logp.reshape(-1)),
            "value": torch.as_tensor(self.val.reshape(-1)),
            "adv": adv.reshape(-1),
            "ret": ret.reshape(-1),
        }


def train(args: MAPPOArgs, resume: bool = False, progress: bool = True) -> Path:
    """Train; returns the output folder (``mappo.pt``, ``config.json``, ``curve.csv``).

    ``COMMAND`` (``training.rerun.write_command``) is written when the folder is made:
    the command line that reruns these settings.
    """
    from stable_baselines3.common.logger import configure
    from tqdm import tqdm

    check_args(args)
    if args.self_play:
        raise ValueError(
            f"self_play={args.self_play}: self-play is training.selfplay.run "
            "(pursuit-train --algo mappo --self-play ROUNDS), not one MAPPO run"
        )
    out = Path(args.out)
    torch.use_deterministic_algorithms(True)
    torch.set_num_threads(1)
    venv = make_vec_env(args)
    names = list(venv.possible_agents)
    side = "evader_" if args.role == "evader" else "pursuer_"
    if any(not a.startswith(side) for a in names):
        raise ValueError(
            f"MAPPO with role={args.role!r} trains the {side[:-1]}s alone; the env's agents "
            f"are {names} (the other side must be scripted: --evader or --opponent)"
        )
    n = len(names)
    obs_dim = int(venv.observation_space(names[0]).shape[0])
    state_dim = int(venv.state_space.shape[0])
    scale = scale_of(make_env(args), args)
    p = venv.params
    s_scale = state_scale(int(p.n_pursuers), state_dim, float(p.speed[0]), float(p.accel[0]))
    features = features_for(venv, args)
    torch.manual_seed(args.seed)
    model = MAPPO(obs_dim, state_dim, args, scale, s_scale, features)
    config = {
        **record_args(args),
        "algo": "mappo",
        "obs_dim": obs_dim,
        "state_dim": state_dim,
        "n_pursuers": int(p.n_pursuers),
        "role": args.role,
        "obs_scale": [float(x) for x in scale],
        "state_scale": [float(x) for x in s_scale],
        "features": None if features is None else list(features),
    }
    start, wall0 = 0, 0.0
    if resume and (out / MAPPO_FILE).exists():
        start, wall0 = resume_from(model, out / MAPPO_FILE, config, args)
    else:
        resume = False
        if args.init_from:  # another run's networks, this run's count of updates
            load_checked(model, args.init_from, config, args, "start from")
            model.updates = 0
    out.mkdir(parents=True, exist_ok=True)
    write_command(out, "mappo", args, CLI_FIELDS)
    # a resumed run continues from fresh streams derived from the seed and the update count
    seq = np.random.SeedSequence([args.seed, model.updates])
    rng = np.random.default_rng(seq)
    torch.manual_seed(int(seq.generate_state(1)[0]))
    env_seed = args.seed if not resume else int(seq.generate_state(2)[1] % 2**31)
    obs, _ = venv.reset(seed=env_seed)
    state = venv.state()
    logger = configure(str(out / "logs"), ["csv", "tensorboard"])
    curve_path = out / "curve.csv"
    if not resume or not curve_path.exists():
        curve_path.write_text("step,success_rate,capture_time,wall_time\n")
    t0 = time.perf_counter() - wall0
    roll = Rollout(args.n_steps, args.num_envs, n, obs_dim, state_dim)
    roll.won = lambda info: learner_won(args, info)
    if args.shield_in_loop:
        roll.shield, roll.penalty = TrainingShield(), float(args.shield_penalty)
    step = start
    bar = tqdm(
        total=args.steps, initial=min(start, args.steps), desc="mappo", unit="step",
        disable=not progress,
    )  # fmt: skip
    while step < args.steps:
        obs, state = roll.collect(model, venv, names, obs, state)
        stats = model.update(roll.batch(model, names, obs, state, args), rng)
        before, step = step, step + args.num_envs * args.n_steps
        bar.update(min(step, args.steps) - min(before, args.steps))
        for k, v in stats.items():
            logger.record(f"train/{k}", v)
        logger.record("train/reward_per_step", float(roll.rew.mean()))
        if roll.episodes:
            logger.record("train/episode_success", roll.wins / roll.episodes)
            roll.episodes = roll.wins = 0
        if roll.shield is not None and roll.shield.decisions:
            logger.record("train/shield_changed", roll.shield.changed / roll.shield.decisions)
            roll.shield.changed = roll.shield.decisions = 0
        logger.record("time/wall", time.perf_counter() - t0)
        logger.dump(step)
        if args.eval_every and step // args.eval_every > before // args.eval_every:
            ev = evaluate(model, args, args.eval_episodes, seed=10_000)
            wall = time.perf_counter() - t0
            with curve_path.open("a") as f:
                f.write(f"{step},{ev['success_rate']},{ev['capture_time']},{wall:.1f}\n")
            logger.record("eval/success_rate", ev["success_rate"])
            logger.record("eval/capture_time", ev["capture_time"])
            logger.dump(step)
            bar.set_postfix(success=ev["success_rate"])
            save(out, model, config, step, wall)
    bar.close()
    venv.close()
    save(out, model, config, step, time.perf_counter() - t0)
    plot_curve(curve_path, out / "curve.png")
    return out


CLI_FIELDS = cli_fields(MAPPOArgs, exclude=MADDPG_ENV_FIELDS)
"""MAPPOArgs fields exposed as ``pursuit-train --algo mappo`` flags."""


def parser() -> CliParser:
    """The ``pursuit-train --algo mappo`` parser (``training.common.trainer_parser``)."""
    return trainer_parser("mappo", __doc__.splitlines()[0], MAPPOArgs, CLI_FIELDS)


def main(argv: list[str] | None = None) -> int:
    """``pursuit-train --algo mappo ...``."""
    doc = __doc__.splitlines()[0]
    return run_trainer("mappo", doc, MAPPOArgs, CLI_FIELDS, train, MAPPO_FILE, argv, check_args)


if __name__ == "__main__":
    raise SystemExit(main())

__all__ = [
    "MAPPO",
    "Critic",
    "MAPPOArgs",
    "MAPPOPursuer",
    "TrainingShield",
    "ValueNorm",
    "bootstrap_values",
    "gae",
    "main",
    "state_scale",
    "train",
]
