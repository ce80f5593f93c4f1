"""Learned pursuers at execution: the MADDPG actor network and its checkpoint loader.

``training`` imports the network from here to train it; ``agents`` never imports
``training``, and torch is imported only when a learned policy is made. A checkpoint is
a ``torch.save`` dict with ``format`` ("pursuit-maddpg-1"), ``config`` (obs_dim,
n_pursuers, hidden, scenario, evader, ...) and ``actors`` (one state dict per pursuer).
"""

from __future__ import annotations

import pickle
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from pursuit_env import AgentView, encode

FORMAT = "pursuit-maddpg-1"


def observation_scale(
    n_pursuers: int,
    n_obstacle_obs: int,
    speed: float,
    accel: float,
    length: float,
    obstacle_length: float | None = None,
) -> np.ndarray:
    """Per-entry factors that bring ``encode`` vectors to order one (see ``pursuit_env.view``).

    Velocities are divided by ``speed`` [m/s], accelerations by ``accel`` [m/s^2],
    positions and offsets by ``length`` [m], the offsets to the nearest obstacle points
    by ``obstacle_length`` [m] (default ``length``; a short one makes a near wall stand
    out); obstacle flags stay 1.
    """
    ol = length if obstacle_length is None else obstacle_length
    n, k = n_pursuers, n_obstacle_obs
    s = np.empty(6 + 4 * n + 3 * k, np.float32)
    s[0:2], s[2:4], s[4:6] = 1 / speed, 1 / accel, 1 / length
    for j in range(n):
        s[6 + 4 * j : 8 + 4 * j] = 1 / length
        s[8 + 4 * j : 10 + 4 * j] = 1 / speed
    for j in range(k):
        s[6 + 4 * n + 3 * j : 8 + 4 * n + 3 * j] = 1 / ol
        s[8 + 4 * n + 3 * j] = 1.0
    return s


def make_actor(
    obs_dim: int,
    hidden: int = 64,
    scale: Any = None,
    features: tuple[int, int] | None = None,
) -> Any:
    """The actor: obs -> hidden -> hidden -> 2, tanh-bounded (torch.nn.Module).

    With ``scale`` (a length-``obs_dim`` vector, see ``observation_scale``) the input
    is first multiplied by it (a fixed buffer, saved in the state dict). With
    ``features = (n_pursuers, n_obstacle_obs)`` the (scaled) input is then extended by
    ``range_features`` (no parameters).
    """
    from torch import nn

    layers: list[Any] = []
    if scale is not None:
        layers.append(_scale_module(_tensor(scale)))
    width = obs_dim
    if features is not None:
        layers.append(range_features(*features))
        width += n_range_features(*features)
    return nn.Sequential(
        *layers,
        nn.Linear(width, hidden),
        nn.ReLU(),
        nn.Linear(hidden, hidden),
        nn.ReLU(),
        nn.Linear(hidden, 2),
        nn.Tanh(),
    )


def _tensor(x: Any) -> Any:
    import torch

    return torch.as_tensor(np.asarray(x, np.float32))


def n_range_features(n_pursuers: int, n_obstacle_obs: int) -> int:
    """How many entries ``range_features`` appends: two per other robot and per obstacle slot."""
    return 2 * (n_pursuers + n_obstacle_obs)


def range_features(n_pursuers: int, n_obstacle_obs: int) -> Any:
    """A module appending each offset's length and approach speed to an observation.

    For every other robot (in the observation's order) and every obstacle slot of the
    ``pursuit_env.view`` layout, the length of the offset (the range, in the units the
    input is scaled to: m / length) and the speed at which that range is closing
    (positive when approaching; the own velocity for obstacles, the relative velocity
    for robots; in the velocity's units). An empty obstacle slot gives 0 and 0. A
    range is a norm, which a small ReLU network can only approximate piecewise; near
    a wall or a teammate the piecewise approximation is where contacts come from, so
    the ranges are handed to it. Fixed arithmetic, no parameters, nothing in the
    state dict.
    """
    import torch
    from torch import nn

    n, k = n_pursuers, n_obstacle_obs
    off, vel, sign = [], [], []
    for j in range(n):  # other robots: offset at 6 + 4j, relative velocity at 8 + 4j
        off.append([6 + 4 * j, 7 + 4 * j])
        vel.append([8 + 4 * j, 9 + 4 * j])
        sign.append(-1.0)  # o' = v_rel: the range closes at -o . v_rel / |o|
    for j in range(k):  # obstacle slots: offset at 6 + 4n + 3j; the own velocity at 0
        off.append([6 + 4 * n + 3 * j, 7 + 4 * n + 3 * j])
        vel.append([0, 1])
        sign.append(1.0)  # a static point: o' = -v, the range closes at o . v / |o|

    class RangeFeatures(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.register_buffer("off", torch.tensor(off), persistent=False)
            self.register_buffer("vel", torch.tensor(vel), persistent=False)
            self.register_buffer("sign", torch.tensor(sign), persistent=False)

        def forward(self, x: Any) -> Any:
            o = x[..., self.off]  # (..., F, 2)
            w = x[..., self.vel] * self.sign[:, None]
            r = torch.sqrt((o * o).sum(-1) + 1e-12)
            closing = (o * w).sum(-1) / (r + 1e-6)
            return torch.cat([x, r, closing], dim=-1)

    return RangeFeatures()


def _scale_module(scale: Any) -> Any:
    """A fixed elementwise input scaling as a torch module (torch imported lazily)."""
    from torch import nn

    class Scale(nn.Module):
        def __init__(self, s: Any) -> None:
            super().__init__()
            self.register_buffer("scale", s)

        def forward(self, x: Any) -> Any:
            return x * self.scale

    return Scale(scale)


def checked_observation(view: AgentView, path: str, config: dict[str, Any]) -> np.ndarray:
    """``encode(view)``, after checking the view against a checkpoint's config.

    Raises ValueError naming ``path`` when the team size or observation size differs.
    """
    n = int(config["n_pursuers"])
    if view.n_pursuers != n:
        raise ValueError(
            f"checkpoint {path} was trained with n_pursuers={n}, the env has {view.n_pursuers}"
        )
    obs = encode(view)
    if obs.shape[0] != int(config["obs_dim"]):
        raise ValueError(
            f"checkpoint {path} expects observations of size {config['obs_dim']}, "
            f"the env gives {obs.shape[0]}"
        )
    return obs


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Read a checkpoint; a missing or corrupt file raises ValueError naming it."""
    import torch

    p = Path(path)
    if p.is_dir():
        p = p / "maddpg.pt"
    if not p.exists():
        raise ValueError(f"checkpoint {p} does not exist")
    try:
        ckpt = torch.load(p, map_location="cpu", weights_only=False)
    except (
        RuntimeError,
        OSError,
        EOFError,
        ValueError,
        AttributeError,
        pickle.UnpicklingError,
    ) as exc:
        raise ValueError(f"checkpoint {p} is not a readable torch file: {exc}") from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        raise ValueError(f"checkpoint {p} is not a {FORMAT} checkpoint")
    ckpt["path"] = str(p)
    return ckpt


class LearnedPursuer:
    """A trained MADDPG actor as a per-robot Policy (``make_policy("maddpg", checkpoint=)``).

    Each pursuer runs the actor trained for its index on ``encode(view)``. The first
    ``act`` checks the view against the checkpoint (observation size, number of
    pursuers) and raises ValueError naming the file and what does not match.
    """

    def __init__(self, checkpoint: str | Path | None = None) -> None:
        """Load ``checkpoint`` (a file, or a folder holding ``maddpg.pt``)."""
        if checkpoint is None:
            raise ValueError("maddpg needs checkpoint=PATH (e.g. checkpoints/maddpg/table1-gp)")
        import torch

        self._torch = torch
        ck = load_checkpoint(checkpoint)
        self.path = ck["path"]
        self.config = ck["config"]
        obs_dim, hidden = int(self.config["obs_dim"]), int(self.config["hidden"])
        features = self.config.get("features")
        feats = tuple(int(x) for x in features) if features else None
        self.actors = []
        for k, state in enumerate(ck["actors"]):
            net = make_actor(obs_dim, hidden, self.config.get("obs_scale"), feats)
            try:
                net.load_state_dict(state)
            except RuntimeError as exc:
                raise ValueError(f"checkpoint {self.path}: actor {k} does not fit: {exc}") from None
            net.eval()
            self.actors.append(net)

    def reset(self, seed: int | None = None) -> None:
        """Nothing to forget (the actor is deterministic)."""

    def act(self, view: AgentView) -> np.ndarray:
        """The actor's action for this robot's observation."""
        obs = checked_observation(view, self.path, self.config)
        with self._torch.no_grad():
            a = self.actors[view.index](self._torch.as_tensor(obs[None, :]))[0].numpy()
        return a.astype(np.float32)


SB3_FORMAT = "pursuit-sb3-1"


class SB3Pursuer:
    """A trained PS-PPO policy (stable-baselines3) as a per-robot Policy.

    ``make_policy("sb3", checkpoint=DIR)``: ``DIR`` holds ``sb3.zip`` and
    ``config.json`` (written by ``pursuit-train --algo sb3``). Every pursuer runs the
    one shared network on its own scaled ``encode(view)``, deterministically. A missing,
    corrupt or mismatched checkpoint raises ValueError naming the file and the mismatch.
    """

    def __init__(self, checkpoint: str | Path | None = None) -> None:
        """Load ``checkpoint`` (a folder, or its ``sb3.zip``)."""
        if checkpoint is None:
            raise ValueError("sb3 needs checkpoint=PATH (e.g. checkpoints/sb3/table1-gp)")
        p = Path(checkpoint)
        folder = p if p.is_dir() else p.parent
        zip_path, cfg_path = folder / "sb3.zip", folder / "config.json"
        for f in (zip_path, cfg_path):
            if not f.exists():
                raise ValueError(f"checkpoint {f} does not exist")
        import json

        try:
            self.config = json.loads(cfg_path.read_text())
        except (OSError, ValueError) as exc:
            raise ValueError(f"checkpoint {cfg_path} is not readable JSON: {exc}") from None
        if not isinstance(self.config, dict) or self.config.get("format") != SB3_FORMAT:
            raise ValueError(f"checkpoint {cfg_path} is not a {SB3_FORMAT} config")
        import torch
        from stable_baselines3 import PPO

        self._torch = torch
        try:
            self.model = PPO.load(zip_path, device="cpu")
        except (
            zipfile.BadZipFile,
            KeyError,
            ValueError,
            RuntimeError,
            OSError,
            EOFError,
            AttributeError,
            pickle.UnpicklingError,
        ) as exc:
            raise ValueError(f"checkpoint {zip_path} is not a readable SB3 model: {exc}") from None
        shape = self.model.observation_space.shape
        if shape != (int(self.config["obs_dim"]),):
            raise ValueError(
                f"checkpoint {zip_path}: the model's observation shape {shape} does not match "
                f"config.json obs_dim={self.config['obs_dim']}"
            )
        self.path = str(zip_path)
        self.scale = np.asarray(self.config["obs_scale"], np.float32)

    def reset(self, seed: int | None = None) -> None:
        """Nothing to forget (the policy is deterministic)."""

    def act(self, view: AgentView) -> np.ndarray:
        """The shared policy's mean action for this robot's observation."""
        obs = checked_observation(view, self.path, self.config)
        with self._torch.no_grad():  # the policy's mean action, as predict() gives it
            x = self._torch.as_tensor((obs * self.scale)[None], dtype=self._torch.float32)
            a = self.model.policy._predict(x, deterministic=True)[0].numpy()
        return np.clip(np.asarray(a, np.float32), -1.0, 1.0)
