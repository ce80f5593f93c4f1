"""MADDPG's networks: per-pursuer actors and centralised critics, separate or shared.

``Actors`` / ``Critic``: n separate networks stacked into one module (``StackedMLP``),
so one batched call serves all n and Adam and the gradient clipping act on each member
as on a separate network; ``Critic`` optionally holds MATD3's twin critics.
``SharedActors`` / ``SharedCritic``: parameter sharing, one network for all pursuers fed
each pursuer's one-hot index. Every actor exports per-pursuer ``agents.networks.make_actor``
state dicts (what execution loads).
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import torch
from torch import nn

from agents.networks import n_range_features, range_features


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

    Mirrors the modules ``agents.networks.make_actor`` puts in front of its first Linear.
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
        """Actor i as the state dict of ``agents.networks.make_actor`` (for execution)."""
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
    bias, so execution loads a plain per-pursuer actor (``agents.networks.make_actor``).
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
        """Pursuer i's actor as the state dict of ``agents.networks.make_actor``."""
        off, width = self.pre.n_modules, self.pre.width
        sd = self.net.member_state_dict(0, prefix_offset=off)
        w = sd[f"{off}.weight"]  # (hidden, width + n): the index columns fold into b
        sd[f"{off}.bias"] = sd[f"{off}.bias"] + w[:, width + i]
        sd[f"{off}.weight"] = w[:, :width].contiguous()
        return {**self.pre.export(), **sd}
