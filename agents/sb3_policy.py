"""The PS-PPO (stable-baselines3) pursuer at execution: the ``pursuit-sb3-1`` checkpoint.

``pursuit-train --algo sb3`` (``training.sb3``) writes a folder with SB3's own ``sb3.zip``
and a ``config.json``. Only the zip's torch members are read, as data only
(``agents.checkpoints.read_tensor_data``); its cloudpickled ``data`` member never is.
Errors are ``CheckpointError`` naming the file. See docs/checkpoints.md.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from agents.checkpoints import (
    CheckpointError,
    check_layout,
    check_state_dict,
    checked_observation,
    config_int,
    config_scale,
    read_actor_file,
    read_tensor_data,
)
from pursuit_env import AgentView

SB3_FORMAT = "pursuit-sb3-1"
"""The format tag of an SB3 checkpoint's ``config.json``."""

SB3_WEIGHTS = ("policy.pth", "policy.optimizer.pth")
"""The members of an SB3 zip this project reads (with ``read_tensor_data``). The
zip's ``data`` member (SB3's JSON, with cloudpickled entries) is never read."""


def sb3_paths(checkpoint: str | Path) -> tuple[Path, Path]:
    """``(sb3.zip, config.json)`` of a checkpoint folder, or of a zip and its folder.

    Raises CheckpointError naming the path given, or the file that is missing.
    """
    p = Path(checkpoint)
    if p.is_dir():
        zip_path = p / "sb3.zip"
    elif p.is_file():
        zip_path = p
    else:
        raise CheckpointError(f"checkpoint {p} does not exist")
    cfg_path = zip_path.parent / "config.json"
    for f in (zip_path, cfg_path):
        if not f.is_file():
            raise CheckpointError(f"checkpoint {f} does not exist")
    return zip_path, cfg_path


def read_sb3_config(cfg_path: str | Path) -> dict[str, Any]:
    """Read and check an SB3 checkpoint's ``config.json`` (format, sizes, obs_scale).

    Raises CheckpointError naming the file and the field that is wrong.
    """
    import json

    p = Path(cfg_path)
    try:
        config = json.loads(p.read_text())
    except (OSError, ValueError) as exc:  # UnicodeDecodeError and JSONDecodeError too
        raise CheckpointError(f"checkpoint {p} is not readable JSON: {exc}") from None
    if not isinstance(config, dict) or config.get("format") != SB3_FORMAT:
        raise CheckpointError(f"checkpoint {p} is not a {SB3_FORMAT} config")
    obs_dim, _ = check_layout(config, p)
    config_int(config, "hidden", p)
    if config_scale(config, p, obs_dim) is None:
        raise CheckpointError(f"checkpoint {p}: config obs_scale is missing")
    return config


def read_sb3_weights(
    zip_path: str | Path, members: tuple[str, ...] = SB3_WEIGHTS[:1]
) -> dict[str, Any]:
    """SB3 zip members as data only: ``{"policy": state dict, ...}`` (names without ``.pth``).

    Each member is read through ``zipfile`` (which checks its CRC-32) and decoded with
    ``read_tensor_data``. Raises CheckpointError naming the zip (and member) when the
    archive is damaged, a member is missing, or a member is not plain tensor data.
    """
    p = Path(zip_path)
    out = {}
    try:
        with zipfile.ZipFile(p) as z:
            names = set(z.namelist())
            for m in members:
                if m not in names:
                    raise CheckpointError(
                        f"checkpoint {p} is not a readable SB3 model: it has no {m}"
                    )
                out[m.removesuffix(".pth")] = z.read(m)
    except CheckpointError:
        raise
    except Exception as exc:  # BadZipFile, a bad CRC, truncation, zlib errors, OSError
        raise CheckpointError(
            f"checkpoint {p} is not a readable SB3 model (damaged or not a zip archive: "
            f"{type(exc).__name__}: {exc})"
        ) from exc
    return {k: read_tensor_data(v, f"{p}:{k}.pth") for k, v in out.items()}


def sb3_policy(config: dict[str, Any]) -> Any:
    """A fresh SB3 ``ActorCriticPolicy`` for a ``pursuit-sb3-1`` config (weights untrained).

    Observation space: ``obs_dim`` unbounded float32 entries; action space: [-1, 1]^2;
    ``net_arch = [hidden, hidden]``, SB3's defaults otherwise (tanh, a diagonal Gaussian),
    as ``training.sb3`` trains it.
    """
    import gymnasium
    from stable_baselines3.common.policies import ActorCriticPolicy

    obs_dim, hidden = int(config["obs_dim"]), int(config["hidden"])
    obs_space = gymnasium.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
    act_space = gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float32)
    return ActorCriticPolicy(obs_space, act_space, lambda _: 0.0, net_arch=[hidden, hidden])


SB3_ACTOR_KEYS = {
    "0.weight": "mlp_extractor.policy_net.0.weight",
    "0.bias": "mlp_extractor.policy_net.0.bias",
    "2.weight": "mlp_extractor.policy_net.2.weight",
    "2.bias": "mlp_extractor.policy_net.2.bias",
    "4.weight": "action_net.weight",
    "4.bias": "action_net.bias",
}
"""``sb3_actor``'s state dict keys -> the ``policy.pth`` keys they are taken from."""


def sb3_actor(obs_dim: int, hidden: int) -> Any:
    """The deterministic part of ``sb3_policy`` as plain torch modules (no SB3 needed).

    obs -> Linear -> tanh -> Linear -> tanh -> Linear -> 2: SB3's ``policy_net`` followed
    by its ``action_net``, whose output is the Gaussian's mean, the action SB3 takes
    with ``deterministic=True``. Filled from a ``policy.pth`` state dict by
    ``sb3_actor_state``, it computes the same operations on the same weights as the full
    policy, so the same action bit for bit.
    """
    from torch import nn

    return nn.Sequential(
        nn.Linear(obs_dim, hidden),
        nn.Tanh(),
        nn.Linear(hidden, hidden),
        nn.Tanh(),
        nn.Linear(hidden, 2),
    )


def sb3_actor_state(policy_state: dict[str, Any]) -> dict[str, Any]:
    """``sb3_actor``'s state dict taken from SB3's ``policy.pth`` state dict (no copy)."""
    return {k: policy_state[v] for k, v in SB3_ACTOR_KEYS.items()}


class SB3Pursuer:
    """A trained PS-PPO policy (stable-baselines3) as a per-robot Policy.

    ``make_policy("sb3", checkpoint=DIR)``: ``DIR`` holds ``sb3.zip`` and
    ``config.json`` (written by ``pursuit-train --algo sb3``). The policy network is
    rebuilt from ``config.json`` (``sb3_policy``) and given the weights of the zip's
    ``policy.pth``, read as data only; SB3's ``PPO.load`` is not used (it unpickles the
    zip's ``data`` entry with cloudpickle). ``checkpoint`` may instead be a shipped
    actor file (``agents/shipped/sb3/table1-<evader>.pt``, ``pursuit-actor-1``): its
    weights fill ``sb3_actor``, which gives the same actions without stable-baselines3.
    Every pursuer runs the one shared network on its own scaled ``encode(view)``,
    deterministically. A missing, damaged or mismatched checkpoint raises
    CheckpointError (a ValueError) naming the file and the mismatch.
    """

    def __init__(self, checkpoint: str | Path | None = None) -> None:
        """Load ``checkpoint`` (a folder, its ``sb3.zip``, or a shipped actor file)."""
        if checkpoint is None:
            raise ValueError(
                "sb3 needs checkpoint=PATH (e.g. checkpoints/sb3/table1-gp); "
                "make_policy('sb3') finds one (docs/checkpoints.md)"
            )
        import torch

        self._torch = torch
        p = Path(checkpoint)
        if p.is_file() and p.suffix != ".zip":
            self._load_actor_file(p)
        else:
            self._load_training(p)
        self.scale = np.asarray(self.config["obs_scale"], np.float32)

    def _load_training(self, checkpoint: Path) -> None:
        """The full SB3 policy from a training folder or its ``sb3.zip``."""
        zip_path, cfg_path = sb3_paths(checkpoint)
        self.config = read_sb3_config(cfg_path)
        state = read_sb3_weights(zip_path)["policy"]
        with self._torch.random.fork_rng(devices=[]):  # leaves torch's RNG alone
            self.model = sb3_policy(self.config)
        check_state_dict(state, self.model.state_dict(), zip_path, "policy.pth")
        self.model.load_state_dict(state)
        self.model.set_training_mode(False)
        self.path = str(zip_path)
        self.shipped = False

    def _load_actor_file(self, path: Path) -> None:
        """``sb3_actor`` from a shipped ``pursuit-actor-1`` file."""
        ck = read_actor_file(path, "sb3")
        config = ck["config"]
        obs_dim, hidden = int(config["obs_dim"]), int(config["hidden"])
        if config.get("obs_scale") is None:
            raise CheckpointError(f"checkpoint {path}: config obs_scale is missing")
        if len(ck["actors"]) != 1:
            raise CheckpointError(f"checkpoint {path} holds {len(ck['actors'])} actors, not 1")
        with self._torch.random.fork_rng(devices=[]):  # leaves torch's RNG alone
            self.model = sb3_actor(obs_dim, hidden)
        check_state_dict(ck["actors"][0], self.model.state_dict(), path, "actor 0")
        self.model.load_state_dict(ck["actors"][0])
        self.model.eval()
        self.config = config
        self.path = str(path)
        self.shipped = True

    def reset(self, seed: int | None = None) -> None:
        """Nothing to forget (the policy is deterministic)."""

    def act(self, view: AgentView) -> np.ndarray:
        """The shared policy's mean action for this robot's observation."""
        obs = checked_observation(view, self.path, self.config)
        with self._torch.no_grad():  # the policy's mean action, as predict() gives it
            x = self._torch.as_tensor((obs * self.scale)[None], dtype=self._torch.float32)
            if self.shipped:  # sb3_actor: the mean itself
                a = self.model(x)[0].numpy()
            else:
                a = self.model.get_distribution(x).get_actions(deterministic=True)[0].numpy()
        return np.clip(np.asarray(a, np.float32), -1.0, 1.0)
