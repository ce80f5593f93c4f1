"""MADDPG (Lowe et al. 2017) for the pursuers of pursuit_env, against a scripted evader.

Reads top to bottom: arguments, networks, the update, the loop. Decentralised actors
(``agents.learned.make_actor``: tanh-bounded), one centralised critic per pursuer over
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
import itertools
import json
import math
import random
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.utils import polyak_update
from torch import nn

from agents.learned import (
    FORMAT,
    CheckpointError,
    LearnedPursuer,
    check_finite,
    check_state_dict,
    load_checkpoint,
    n_range_features,
    range_features,
    torch_bytes,
)
from pursuit_env.files import write_atomic
from training.common import (
    EnvArgs,
    cli_fields,
    make_env,
    plot_curve,
    run_trainer,
    scale_of,
    training_reset,
)
from training.common import evaluate as evaluate_policy


@dataclass
class Args(EnvArgs):
    """MADDPG settings (each is a ``pursuit-train --algo maddpg`` flag)."""

    steps: int = 200_000
    out: str = "runs/maddpg"
    eval_every: int = 10_000
    obs_scale: bool = True
    """Scale observations to order one inside the actor and critic
    (``agents.learned.observation_scale``; 10 m, v_max, a_max)."""
    lr_actor: float = 1e-4
    lr_critic: float = 1e-3
    gamma: float = 0.95
    tau: float = 0.01
    batch: int = 256
    buffer: int = 500_000
    hidden: int = 64
    critic_hidden: int = 128
    learning_starts: int = 2_000
    """Uniform random actions until this many steps."""
    train_every: int = 4
    """Env steps between update rounds (one update per agent each)."""
    noise_start: float = 0.3
    noise_end: float = 0.05
    grad_clip: float = 0.5
    range_features: bool = False
    """Hand the actors and critics each offset's range and closing speed
    (``agents.learned.range_features``) beside the observation."""
    twin_critics: bool = False
    """TD3's clipped double-Q (Fujimoto et al. 2018; MATD3, Ackermann et al. 2019): two
    critics per pursuer, the target takes their minimum. Pessimism at the edge of a
    contact, where one smooth critic over-estimates."""
    target_noise: float = 0.0
    """TD3's target policy smoothing: clipped Gaussian noise (std, in action units; clip
    2.5 std) on the target actions."""
    policy_delay: int = 1
    """Critic updates per actor (and target) update (TD3: 2)."""
    share: bool = False
    """Parameter sharing: one actor and one centralised critic for all pursuers, each
    fed the pursuer's one-hot index (BenchMARL's default for homogeneous agents); the
    exported actors are per pursuer as without sharing (the index folded into the bias)."""


class StackedMLP(nn.Module):
    """n independent ReLU MLPs evaluated together: ``(n, B, in) -> (n, B, out)``.

    Member i has its own weights (one slice of each stacked parameter), so this is n
    separate networks; batching them into ``baddbmm`` calls removes the per-network
    kernel overhead that dominated updates at these sizes. Initialised like
    ``nn.Linear`` (uniform +- 1/sqrt(fan_in)). ``tanh`` bounds the output.
    """

    def __init__(self, n: int, sizes: list[int], tanh: bool = False) -> None:
        """``sizes`` = [in, hidden..., out]."""
        super().__init__()
        self.n, self.sizes, self.tanh = n, list(sizes), tanh
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in itertools.pairwise(sizes):
            bound = 1.0 / math.sqrt(fan_in)
            self.weights.append(
                nn.Parameter(torch.empty(n, fan_in, fan_out).uniform_(-bound, bound))
            )
            self.biases.append(nn.Parameter(torch.empty(n, 1, fan_out).uniform_(-bound, bound)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x`` (n, B, in) -> (n, B, out)."""
        last = len(self.weights) - 1
        for k, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = torch.baddbmm(b, x, w)
            if k < last:
                x = torch.relu(x)
        return torch.tanh(x) if self.tanh else x

    def member_state_dict(self, i: int, prefix_offset: int = 0) -> dict[str, torch.Tensor]:
        """Member i as an ``nn.Sequential`` of Linear/ReLU state dict (keys "0.weight", ...).

        ``prefix_offset`` shifts the layer indices (an input module in front).
        """
        out = {}
        for k, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            out[f"{prefix_offset + 2 * k}.weight"] = w[i].detach().t().contiguous().clone()
            out[f"{prefix_offset + 2 * k}.bias"] = b[i, 0].detach().clone()
        return out

    def clip_member_grads(self, max_norm: float) -> None:
        """Clip each member's gradient norm to ``max_norm`` separately."""
        grads = [p.grad for p in self.parameters() if p.grad is not None]
        if not grads:
            return
        sq = sum(g.reshape(self.n, -1).pow(2).sum(dim=1) for g in grads)
        scale = (max_norm / (sq.sqrt() + 1e-6)).clamp(max=1.0)
        for g in grads:
            g.mul_(scale.view(-1, *([1] * (g.dim() - 1))))


class _Pre(nn.Module):
    """The fixed input stage: the observation scale, then (optionally) range features.

    Mirrors the modules ``agents.learned.make_actor`` puts in front of its first Linear.
    """

    def __init__(self, obs_dim: int, scale: Any = None, features: Any = None) -> None:
        super().__init__()
        s = torch.ones(obs_dim) if scale is None else torch.as_tensor(np.asarray(scale))
        self.register_buffer("scale", s.float())
        self.has_scale = scale is not None
        self.feats = None if features is None else range_features(*features)
        self.width = obs_dim + (0 if features is None else n_range_features(*features))
        self.n_modules = int(self.has_scale) + int(features is not None)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        x = obs * self.scale
        return x if self.feats is None else self.feats(x)

    def export(self) -> dict[str, torch.Tensor]:
        """The state-dict entries of make_actor's input modules (the scale buffer)."""
        return {"0.scale": self.scale.clone()} if self.has_scale else {}


class Critic(nn.Module):
    """Q_i(x, a_1..a_n) for every pursuer i: all observations and actions -> n values.

    One centralised critic per pursuer (stacked, see ``StackedMLP``): each sees the
    joint (scaled) observation and the joint action.
    """

    def __init__(
        self,
        n: int,
        obs_dim: int,
        hidden: int,
        scale: Any = None,
        features: Any = None,
        twin: bool = False,
    ) -> None:
        """Two hidden ReLU layers over the joint observation-action vector.

        ``scale`` (length ``obs_dim``) multiplies every pursuer's observation first;
        ``features`` (n_pursuers, n_obstacle_obs) then appends its range features.
        ``twin`` adds a second, independently initialised critic per pursuer
        (``net2``; TD3's clipped double-Q, see ``both``).
        """
        super().__init__()
        self.n = n
        self.pre = _Pre(obs_dim, scale, features)
        sizes = [n * (self.pre.width + 2), hidden, hidden, 1]
        self.net = StackedMLP(n, sizes)
        self.net2 = StackedMLP(n, sizes) if twin else None

    def _joint(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        b = obs.shape[0]
        x = self.pre(obs).reshape(b, -1)
        if act.dim() == 3:
            return torch.cat([x, act.reshape(b, -1)], dim=1).expand(self.n, b, -1)
        # each critic its own joint action
        return torch.cat([x.expand(self.n, b, -1), act.reshape(self.n, b, -1)], dim=2)

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        """``obs`` (B, n, D), ``act`` (B, n, 2) or per critic (n, B, n, 2) -> (n, B)."""
        return self.net(self._joint(obs, act))[..., 0]

    def both(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        """Every critic's value ``(k, n, B)``: k = 2 with ``twin``, else 1."""
        joint = self._joint(obs, act)
        nets = [self.net] if self.net2 is None else [self.net, self.net2]
        return torch.stack([net(joint)[..., 0] for net in nets])

    def clip_member_grads(self, max_norm: float) -> None:
        """Clip each critic's gradient norm separately (twins too)."""
        self.net.clip_member_grads(max_norm)
        if self.net2 is not None:
            self.net2.clip_member_grads(max_norm)


class Actors(nn.Module):
    """The n decentralised actors (stacked): pursuer i's observation -> its action."""

    def __init__(
        self, n: int, obs_dim: int, hidden: int, scale: Any = None, features: Any = None
    ) -> None:
        """Observation -> hidden -> hidden -> 2, tanh-bounded, one network per pursuer."""
        super().__init__()
        self.pre = _Pre(obs_dim, scale, features)
        self.net = StackedMLP(n, [self.pre.width, hidden, hidden, 2], tanh=True)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """``obs`` (B, n, D) -> actions (B, n, 2)."""
        return self.net(self.pre(obs).transpose(0, 1)).transpose(0, 1)

    def export(self, i: int) -> dict[str, torch.Tensor]:
        """Actor i as the state dict of ``agents.learned.make_actor`` (for execution)."""
        return {**self.pre.export(), **self.net.member_state_dict(i, self.pre.n_modules)}


class SharedCritic(nn.Module):
    """Q(x, a_1..a_n, i): one centralised critic for every pursuer, told which by a one-hot.

    The same interface as ``Critic``: ``forward`` returns the n pursuers' values.
    """

    def __init__(
        self, n: int, obs_dim: int, hidden: int, scale: Any = None, features: Any = None
    ) -> None:
        """Two hidden ReLU layers over the joint observation-action vector and the index."""
        super().__init__()
        self.n = n
        self.pre = _Pre(obs_dim, scale, features)
        self.register_buffer("ids", torch.eye(n))
        self.net = StackedMLP(1, [n * (self.pre.width + 2) + n, hidden, hidden, 1])

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        """``obs`` (B, n, D), ``act`` (B, n, 2) or per pursuer (n, B, n, 2) -> (n, B)."""
        b, n = obs.shape[0], self.n
        x = self.pre(obs).reshape(b, -1).expand(n, b, -1)
        a = act.reshape(b, -1).expand(n, b, -1) if act.dim() == 3 else act.reshape(n, b, -1)
        ids = self.ids[:, None, :].expand(n, b, n)
        joint = torch.cat([x, a, ids], dim=2).reshape(1, n * b, -1)
        return self.net(joint).reshape(n, b)

    def clip_member_grads(self, max_norm: float) -> None:
        """Clip the shared critic's gradient norm."""
        self.net.clip_member_grads(max_norm)


class SharedActors(nn.Module):
    """One actor for every pursuer: (observation, one-hot index) -> action.

    The same interface as ``Actors``; ``export(i)`` folds index i into the first layer's
    bias, so execution loads a plain per-pursuer actor (``agents.learned.make_actor``).
    """

    def __init__(
        self, n: int, obs_dim: int, hidden: int, scale: Any = None, features: Any = None
    ) -> None:
        """(Observation, index) -> hidden -> hidden -> 2, tanh-bounded."""
        super().__init__()
        self.n = n
        self.pre = _Pre(obs_dim, scale, features)
        self.register_buffer("ids", torch.eye(n))
        self.net = StackedMLP(1, [self.pre.width + n, hidden, hidden, 2], tanh=True)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """``obs`` (B, n, D) -> actions (B, n, 2)."""
        b, n = obs.shape[0], self.n
        x = torch.cat([self.pre(obs), self.ids.expand(b, n, n)], dim=2)
        return self.net(x.reshape(1, b * n, -1)).reshape(b, n, 2)

    def export(self, i: int) -> dict[str, torch.Tensor]:
        """Pursuer i's actor as the state dict of ``agents.learned.make_actor``."""
        off, width = self.pre.n_modules, self.pre.width
        sd = self.net.member_state_dict(0, prefix_offset=off)
        w = sd[f"{off}.weight"]  # (hidden, width + n): the index columns fold into b
        sd[f"{off}.bias"] = sd[f"{off}.bias"] + w[:, width + i]
        sd[f"{off}.weight"] = w[:, :width].contiguous()
        return {**self.pre.export(), **sd}


def critic_targets(
    reward: torch.Tensor, terminated: torch.Tensor, next_q: torch.Tensor, gamma: float
) -> torch.Tensor:
    """``y = r + gamma (1 - terminated) Q'(x', mu'(o'))``: truncation still bootstraps."""
    return reward + gamma * (1.0 - terminated) * next_q


class Buffer:
    """A ring replay buffer of joint transitions (numpy)."""

    def __init__(self, size: int, n: int, obs_dim: int) -> None:
        """Allocate ``size`` transitions."""
        self.size, self.ptr, self.full = size, 0, False
        self.obs = np.zeros((size, n, obs_dim), np.float32)
        self.next_obs = np.zeros((size, n, obs_dim), np.float32)
        self.act = np.zeros((size, n, 2), np.float32)
        self.rew = np.zeros((size, n), np.float32)
        self.term = np.zeros(size, np.float32)

    def add(self, o: np.ndarray, a: np.ndarray, r: np.ndarray, o2: np.ndarray, term: bool) -> None:
        """Store one joint transition."""
        i = self.ptr
        self.obs[i], self.act[i], self.rew[i], self.next_obs[i], self.term[i] = o, a, r, o2, term
        self.ptr = (i + 1) % self.size
        self.full = self.full or self.ptr == 0

    def __len__(self) -> int:
        """Stored transitions."""
        return self.size if self.full else self.ptr

    def sample(self, rng: np.random.Generator, batch: int) -> dict[str, torch.Tensor]:
        """A uniform batch as tensors."""
        idx = rng.integers(0, len(self), batch)
        return {
            "obs": torch.as_tensor(self.obs[idx]),
            "act": torch.as_tensor(self.act[idx]),
            "rew": torch.as_tensor(self.rew[idx]),
            "next_obs": torch.as_tensor(self.next_obs[idx]),
            "term": torch.as_tensor(self.term[idx]),
        }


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
    config = {**asdict(args), "obs_dim": obs_dim, "n_pursuers": args.pursuers, "step": step}
    config["obs_scale"] = None if scale is None else [float(x) for x in scale]
    config["features"] = None if model.features is None else list(model.features)
    ck = {"format": FORMAT, "config": config, **model.state(), "step": step}
    write_atomic(path / "maddpg.pt", torch_bytes(ck))
    write_atomic(path / "config.json", json.dumps(config, indent=2).encode())


def train(args: Args, resume: bool = False, progress: bool = True) -> Path:
    """Train; returns the output folder (``maddpg.pt``, ``config.json``, ``curve.csv``)."""
    from stable_baselines3.common.logger import configure
    from tqdm import tqdm

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    torch.use_deterministic_algorithms(True)
    torch.set_num_threads(1)
    rng = np.random.default_rng(args.seed)
    env = make_env(args)
    start_rng = np.random.default_rng([args.seed, 1])  # hard starts (training only)
    obs, _ = training_reset(env, args.seed, args, start_rng)
    names = list(env.possible_agents)
    n = len(names)
    obs_dim = env.observation_space(names[0]).shape[0]
    scale = scale_for(env, args)
    features = features_for(env, args)
    model = MADDPG(n, obs_dim, args, scale, features)
    start = 0
    if resume and (out / "maddpg.pt").exists():
        ck = load_checkpoint(out)
        if ck["config"]["obs_dim"] != obs_dim or ck["config"]["n_pursuers"] != n:
            raise ValueError(f"checkpoint {ck['path']} does not match this env (obs/agents)")
        if bool(ck["config"].get("range_features", False)) != args.range_features:
            raise ValueError(
                f"checkpoint {ck['path']} was trained with "
                f"range_features={not args.range_features}; resume it with the same setting"
            )
        if bool(ck["config"].get("twin_critics", False)) != args.twin_critics:
            raise ValueError(
                f"checkpoint {ck['path']} was trained with twin_critics="
                f"{not args.twin_critics}; resume it with the same setting"
            )
        if bool(ck["config"].get("share", False)) != args.share:
            raise ValueError(
                f"checkpoint {ck['path']} was trained with share={not args.share}; "
                f"resume it with the same --share setting"
            )
        model.load(ck)
        start = ck.get("step")
        if isinstance(start, bool) or not isinstance(start, int) or start < 0:
            raise CheckpointError(f"checkpoint {ck['path']}: step={start!r} is not a count")
    logger = configure(str(out / "logs"), ["csv", "tensorboard"])
    buf = Buffer(min(args.buffer, max(args.steps, 1)), n, obs_dim)
    curve_path = out / "curve.csv"
    if not resume or not curve_path.exists():
        curve_path.write_text("step,success_rate,capture_time,wall_time\n")
    t0 = time.perf_counter()
    episode = 0
    bar = tqdm(range(start, args.steps), desc="maddpg", unit="step", disable=not progress)
    for step in bar:
        frac = min(1.0, step / max(1, args.steps))
        sigma = args.noise_start + frac * (args.noise_end - args.noise_start)
        noise = NormalActionNoise(np.zeros(2), np.full(2, sigma))  # public API, same draws
        o = np.stack([obs[a] for a in names])
        if step < args.learning_starts and not resume:
            a = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        else:
            a = np.clip(model.act(o) + np.stack([noise() for _ in range(n)]), -1, 1).astype(
                np.float32
            )
        obs2, rew, term, trunc, _ = env.step({x: a[i] for i, x in enumerate(names)})
        done_term = any(term.values())
        done = done_term or any(trunc.values())
        o2 = np.stack([obs2[x] for x in names]) if obs2 else o
        buf.add(o, a, np.array([rew[x] for x in names], np.float32), o2, done_term)
        obs = obs2
        if done:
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


def main(argv: list[str] | None = None) -> int:
    """``pursuit-train --algo maddpg ...``."""
    doc = __doc__.splitlines()[0]
    return run_trainer("maddpg", doc, Args, CLI_FIELDS, train, "maddpg.pt", argv)


if __name__ == "__main__":
    raise SystemExit(main())

__all__ = [
    "MADDPG",
    "Actors",
    "Args",
    "Critic",
    "LearnedPursuer",
    "SharedActors",
    "SharedCritic",
    "StackedMLP",
    "critic_targets",
    "main",
    "train",
]
