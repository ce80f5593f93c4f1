"""MADDPG (Lowe et al. 2017) for the pursuers of pursuit_env, against a scripted evader.

Reads top to bottom: arguments, networks, the update, the loop. Decentralised actors
(``agents.learned.make_actor``: tanh-bounded), one centralised critic per pursuer over
all observations and all actions, target networks with polyak averaging
(stable-baselines3's ``polyak_update``), the critic's target masked by
``1 - terminated`` only (a truncated episode bootstraps), Gaussian exploration noise
(stable-baselines3's ``NormalActionNoise``) decaying linearly, gradient-norm clipping,
and stable-baselines3's logger for CSV and TensorBoard. Seeded in Python, numpy, torch
and the env, so the same seed gives the same updates.

Hyperparameter defaults follow the paper's MADDPG code (``../shared/ALGORITHMS.md`` 3.1):
lr 1e-4 / 1e-3, gamma 0.95, tau 0.01, batch 256, buffer 5e5; hidden 64.
"""

from __future__ import annotations

import argparse
import csv
import json
import random
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.utils import polyak_update
from torch import nn

import pursuit_env
from agents.learned import FORMAT, LearnedPursuer, load_checkpoint, make_actor, observation_scale


@dataclass
class Args:
    """Training settings (each is a ``pursuit-train`` flag)."""

    scenario: str = "two_obstacles"
    """Scenario name or file."""
    pursuers: int = 3
    """Number of pursuers n."""
    evader: str = "random"
    """Scripted evader policy."""
    steps: int = 200_000
    """Environment steps to train for."""
    seed: int = 0
    """Seed of everything."""
    out: str = "runs/maddpg"
    """Output folder (checkpoint, config, curve)."""
    max_time: float = 120.0
    """Episode limit [s] during training."""
    reward_own_progress: float = 1.0
    """The env's individual shaping: reward per metre a pursuer closes on the evader."""
    reward_collision: float = 5.0
    """The env's penalty per contact a pursuer begins."""
    reward_clearance: float = 0.0
    """The env's per-step penalty for closing within ``clearance_margin`` of an obstacle."""
    end_on_contact: bool = True
    """End a training episode at a pursuer's first contact (env ``end_on_contact``): a
    success needs zero contacts, and sliding along a wall is otherwise cheap."""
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
    eval_every: int = 10_000
    eval_episodes: int = 10
    extra: dict[str, Any] = field(default_factory=dict)
    """Extra env keyword arguments."""


class Critic(nn.Module):
    """Q_i(x, a_1..a_n): all observations and all actions -> one value."""

    def __init__(self, n: int, obs_dim: int, hidden: int, scale: Any = None) -> None:
        """Two hidden ReLU layers over the joint observation-action vector.

        ``scale`` (length ``obs_dim``) multiplies every pursuer's observation first.
        """
        super().__init__()
        s = torch.ones(obs_dim) if scale is None else torch.as_tensor(np.asarray(scale))
        self.register_buffer("scale", s.float())
        self.net = nn.Sequential(
            nn.Linear(n * (obs_dim + 2), hidden),
            nn.ReLU(),
            nn.Linear(hidden, hidden),
            nn.ReLU(),
            nn.Linear(hidden, 1),
        )

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        """``obs`` (B, n, D), ``act`` (B, n, 2) -> (B,)."""
        b = obs.shape[0]
        x = (obs * self.scale).reshape(b, -1)
        return self.net(torch.cat([x, act.reshape(b, -1)], dim=1))[:, 0]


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
    """Actors, critics, their targets and optimisers for n pursuers."""

    def __init__(self, n: int, obs_dim: int, args: Args, scale: Any = None) -> None:
        """Build the networks (call after seeding torch); ``scale`` scales observations."""
        self.n, self.obs_dim, self.args = n, obs_dim, args
        h, hc = args.hidden, args.critic_hidden
        self.actors = [make_actor(obs_dim, h, scale) for _ in range(n)]
        self.critics = [Critic(n, obs_dim, hc, scale) for _ in range(n)]
        self.actors_t = [make_actor(obs_dim, h, scale) for _ in range(n)]
        self.critics_t = [Critic(n, obs_dim, hc, scale) for _ in range(n)]
        for a, at in zip(self.actors, self.actors_t, strict=True):
            at.load_state_dict(a.state_dict())
        for c, ct in zip(self.critics, self.critics_t, strict=True):
            ct.load_state_dict(c.state_dict())
        self.opt_a = [torch.optim.Adam(a.parameters(), lr=args.lr_actor) for a in self.actors]
        self.opt_c = [torch.optim.Adam(c.parameters(), lr=args.lr_critic) for c in self.critics]
        self.updates = 0

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic joint action ``(n, 2)`` for observations ``(n, D)``."""
        with torch.no_grad():
            o = torch.as_tensor(obs, dtype=torch.float32)
            return np.stack([self.actors[i](o[i : i + 1])[0].numpy() for i in range(self.n)])

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        """One critic and one actor step for every pursuer; then the targets."""
        obs, act, rew = batch["obs"], batch["act"], batch["rew"]
        nxt, term = batch["next_obs"], batch["term"]
        with torch.no_grad():
            next_act = torch.stack([self.actors_t[j](nxt[:, j]) for j in range(self.n)], dim=1)
        stats = {}
        for i in range(self.n):
            with torch.no_grad():
                y = critic_targets(
                    rew[:, i], term, self.critics_t[i](nxt, next_act), self.args.gamma
                )
            q = self.critics[i](obs, act)
            loss_c = ((q - y) ** 2).mean()
            self.opt_c[i].zero_grad()
            loss_c.backward()
            nn.utils.clip_grad_norm_(self.critics[i].parameters(), self.args.grad_clip)
            self.opt_c[i].step()
            mine = act.clone()
            mine[:, i] = self.actors[i](obs[:, i])
            loss_a = -self.critics[i](obs, mine).mean()
            self.opt_a[i].zero_grad()
            loss_a.backward()
            nn.utils.clip_grad_norm_(self.actors[i].parameters(), self.args.grad_clip)
            self.opt_a[i].step()
            stats[f"critic_loss_{i}"] = loss_c.item()
            stats[f"actor_loss_{i}"] = loss_a.item()
        for nets, targets in ((self.actors, self.actors_t), (self.critics, self.critics_t)):
            for net, tgt in zip(nets, targets, strict=True):
                polyak_update(net.parameters(), tgt.parameters(), self.args.tau)
        self.updates += 1
        return stats

    def state(self) -> dict[str, Any]:
        """Everything ``--resume`` needs (the replay buffer is not saved)."""
        return {
            "actors": [a.state_dict() for a in self.actors],
            "critics": [c.state_dict() for c in self.critics],
            "actors_t": [a.state_dict() for a in self.actors_t],
            "critics_t": [c.state_dict() for c in self.critics_t],
            "opt_a": [o.state_dict() for o in self.opt_a],
            "opt_c": [o.state_dict() for o in self.opt_c],
            "updates": self.updates,
        }

    def load(self, ck: dict[str, Any]) -> None:
        """Restore from ``state()``."""
        for key, nets in (
            ("actors", self.actors),
            ("critics", self.critics),
            ("actors_t", self.actors_t),
            ("critics_t", self.critics_t),
            ("opt_a", self.opt_a),
            ("opt_c", self.opt_c),
        ):
            for net, sd in zip(nets, ck[key], strict=True):
                net.load_state_dict(sd)
        self.updates = int(ck["updates"])


def make_env(args: Args) -> Any:
    """The training env: pursuers are agents, the evader is scripted."""
    return pursuit_env.parallel_env(
        scenario=args.scenario,
        n_pursuers=args.pursuers,
        evader_policy=args.evader,
        max_time=args.max_time,
        reward_own_progress=args.reward_own_progress,
        reward_collision=args.reward_collision,
        reward_clearance=args.reward_clearance,
        end_on_contact=args.end_on_contact,
        **args.extra,
    )


def scale_for(env: Any, args: Args) -> np.ndarray | None:
    """The observation scale of this env (None unless ``args.obs_scale``)."""
    if not args.obs_scale:
        return None
    p = env.unwrapped.params
    return observation_scale(
        p.n_pursuers,
        env.unwrapped.config.n_obstacle_obs,
        float(p.speed[0]),
        float(p.accel[0]),
        10.0,
    )


def evaluate(model: MADDPG, args: Args, episodes: int, seed: int) -> dict[str, float]:
    """Success rate and mean capture time of the deterministic actors [s]."""
    env = make_env(args)
    wins, times = 0, []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        info: dict[str, Any] = {}
        while env.agents:
            a = model.act(np.stack([obs[x] for x in env.agents]))
            obs, _, _, _, infos = env.step({x: a[i] for i, x in enumerate(env.agents)})
            info = next(iter(infos.values()), info)
        c = info["collisions"]
        ok = info["outcome"] == "captured" and c["pursuer_obstacle"] + c["pursuer_pursuer"] == 0
        wins += ok
        if info["outcome"] == "captured":
            times.append(info["time"])
    return {
        "success_rate": wins / episodes,
        "capture_time": float(np.mean(times)) if times else float("nan"),
    }


def save(path: Path, model: MADDPG, args: Args, obs_dim: int, step: int, scale: Any = None) -> None:
    """Write ``maddpg.pt`` (format, config, actors and the resume state)."""
    config = {**asdict(args), "obs_dim": obs_dim, "n_pursuers": args.pursuers, "step": step}
    config["obs_scale"] = None if scale is None else [float(x) for x in scale]
    torch.save(
        {"format": FORMAT, "config": config, **model.state(), "step": step}, path / "maddpg.pt"
    )
    (path / "config.json").write_text(json.dumps(config, indent=2))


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
    obs, _ = env.reset(seed=args.seed)
    names = list(env.possible_agents)
    n = len(names)
    obs_dim = env.observation_space(names[0]).shape[0]
    scale = scale_for(env, args)
    model = MADDPG(n, obs_dim, args, scale)
    start = 0
    if resume and (out / "maddpg.pt").exists():
        ck = load_checkpoint(out)
        if ck["config"]["obs_dim"] != obs_dim or ck["config"]["n_pursuers"] != n:
            raise ValueError(f"checkpoint {ck['path']} does not match this env (obs/agents)")
        model.load(ck)
        start = int(ck["step"])
    logger = configure(str(out / "logs"), ["csv", "tensorboard"])
    noise = NormalActionNoise(np.zeros(2), np.full(2, args.noise_start))
    buf = Buffer(min(args.buffer, max(args.steps, 1)), n, obs_dim)
    curve_path = out / "curve.csv"
    if not resume or not curve_path.exists():
        curve_path.write_text("step,success_rate,capture_time,wall_time\n")
    t0 = time.perf_counter()
    episode = 0
    bar = tqdm(range(start, args.steps), desc="maddpg", unit="step", disable=not progress)
    for step in bar:
        frac = min(1.0, step / max(1, args.steps))
        noise._sigma = np.full(2, args.noise_start + frac * (args.noise_end - args.noise_start))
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
            obs, _ = env.reset(seed=args.seed + 1000 + episode)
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
                    f"{step + 1},{ev['success_rate']},{ev['capture_time']},{time.perf_counter() - t0:.1f}\n"
                )
            logger.record("eval/success_rate", ev["success_rate"])
            logger.record("eval/capture_time", ev["capture_time"])
            logger.dump(step + 1)
            bar.set_postfix(success=ev["success_rate"])
            save(out, model, args, obs_dim, step + 1, scale)
    save(out, model, args, obs_dim, args.steps, scale)
    _plot_curve(curve_path, out / "curve.png")
    return out


def _plot_curve(csv_path: Path, png: Path) -> None:
    rows = list(csv.DictReader(csv_path.open()))
    if not rows:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = [int(r["step"]) for r in rows]
    fig, ax = plt.subplots(figsize=(5, 3))
    ax.plot(s, [float(r["success_rate"]) for r in rows], "o-")
    ax.set_xlabel("env steps")
    ax.set_ylabel("success rate (eval)")
    ax.set_ylim(-0.05, 1.05)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(png, dpi=80)
    plt.close(fig)


CLI_FIELDS = (
    "scenario",
    "pursuers",
    "evader",
    "steps",
    "seed",
    "out",
    "max_time",
    "eval_every",
    "eval_episodes",
    "learning_starts",
    "batch",
    "train_every",
    "lr_actor",
    "lr_critic",
    "gamma",
    "noise_start",
    "noise_end",
    "reward_own_progress",
    "reward_collision",
    "reward_clearance",
    "end_on_contact",
)
"""Args fields exposed as ``pursuit-train`` flags."""


def main(argv: list[str] | None = None) -> int:
    """``pursuit-train --algo maddpg ...``."""
    from training.cli import add_fields

    ap = argparse.ArgumentParser(
        prog="pursuit-train --algo maddpg", description=__doc__.splitlines()[0]
    )
    ap.add_argument("--algo", default="maddpg", choices=["maddpg"])
    add_fields(ap, Args, CLI_FIELDS)
    ap.add_argument("--resume", action="store_true")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    kw = {f: getattr(a, f) for f in CLI_FIELDS}
    out = train(Args(**kw), resume=a.resume, progress=not a.quiet)
    print(f"wrote {out / 'maddpg.pt'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

__all__ = ["MADDPG", "Args", "Critic", "LearnedPursuer", "critic_targets", "main", "train"]
