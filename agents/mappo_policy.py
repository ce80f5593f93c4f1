"""A trained MAPPO actor at execution: the ``pursuit-mappo-1`` checkpoint and its reader.

``pursuit-train --algo mappo`` (``training.mappo``) writes ``mappo.pt``: a ``torch.save``
dict of tensors and plain containers with ``format`` ("pursuit-mappo-1"), ``config``
(obs_dim, n_pursuers, hidden, obs_scale, features, ...), ``actor`` (the state dict of
``agents.learned.make_actor``: the tanh-bounded mean of the shared Gaussian policy) and
the resume state (``networks``: critic, log-std, optimisers, value normaliser). Read as
data only (``agents.learned.read_tensor_data``); every error is a ``CheckpointError``
naming the file. One actor serves every pursuer, each on its own observation; the action
is the policy's mean (deterministic).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from agents.checkpoints import (
    CheckpointError,
    check_state_dict,
    checked_observation,
    config_int,
    config_scale,
    read_tensor_data,
)
from agents.networks import make_actor
from pursuit_env import AgentView
from pursuit_env.view import obs_size, obstacle_slots

MAPPO_FORMAT = "pursuit-mappo-1"
"""The format tag of a MAPPO checkpoint."""

MAPPO_FILE = "mappo.pt"
"""The checkpoint's file name inside a run folder."""


def mappo_features(config: dict[str, Any], path: str | Path) -> tuple[int, int] | None:
    """``config["features"]``: None or ``(n_pursuers, n_obstacle_obs)`` of the layout.

    Raises CheckpointError naming ``path`` when it does not fit ``obs_dim`` and
    ``n_pursuers``.
    """
    features = config.get("features")
    if features is None:
        return None
    ok = isinstance(features, list) and len(features) == 2
    ok = ok and all(isinstance(x, int) and not isinstance(x, bool) for x in features)
    n, obs_dim = config.get("n_pursuers"), config.get("obs_dim")
    if not ok or features[0] != n or obs_size(features[0], features[1]) != obs_dim:
        raise CheckpointError(
            f"checkpoint {path}: config features={features!r} is not "
            "[n_pursuers, n_obstacle_obs] of this observation layout"
        )
    return int(features[0]), int(features[1])


def read_mappo(path: str | Path) -> dict[str, Any]:
    """Read and check a ``pursuit-mappo-1`` file as data only.

    ``path`` is the file or a folder holding ``mappo.pt``. Checks the format tag, the
    config's sizes (obs_dim fits n_pursuers' observation layout, hidden), the observation
    scale, the range-feature setting and the actor's keys, shapes, dtype and finiteness.
    Returns the dict with ``path`` (the file read) and ``actor_args`` (``make_actor``'s
    arguments) added. Raises CheckpointError naming the file and what is wrong.
    """
    p = Path(path)
    if p.is_dir():
        p = p / MAPPO_FILE
    if not p.is_file():
        raise CheckpointError(f"checkpoint {p} does not exist")
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise CheckpointError(f"checkpoint {p} cannot be read: {exc}") from exc
    ck = read_tensor_data(data, p)
    if not isinstance(ck, dict) or ck.get("format") != MAPPO_FORMAT:
        raise CheckpointError(f"checkpoint {p} is not a {MAPPO_FORMAT} checkpoint")
    config = ck.get("config")
    if not isinstance(config, dict):
        raise CheckpointError(f"checkpoint {p} has no config dict")
    obs_dim = config_int(config, "obs_dim", p)
    n = config_int(config, "n_pursuers", p)
    if obstacle_slots(obs_dim, n) is None:
        raise CheckpointError(
            f"checkpoint {p}: config obs_dim={obs_dim} does not fit n_pursuers={n} "
            "(expected 6 + 4 n_pursuers + 3 n_obstacle_obs)"
        )
    hidden = config_int(config, "hidden", p)
    scale = config_scale(config, p, obs_dim)
    feats = mappo_features(config, p)
    expected = make_actor(obs_dim, hidden, scale, feats).state_dict()
    check_state_dict(ck.get("actor"), expected, p, "actor")
    ck["path"] = str(p)
    ck["actor_args"] = (obs_dim, hidden, scale, feats)
    return ck


class MAPPOPursuer:
    """A trained MAPPO actor as a per-robot Policy (``make_policy("mappo", checkpoint=)``).

    Every pursuer runs the one shared actor on its own ``encode(view)`` and takes the
    Gaussian policy's mean (tanh-bounded, so within [-1, 1]). The checkpoint is read as
    data only and checked when the policy is made (``read_mappo``); the first ``act``
    checks the view against it (observation size, number of pursuers) and raises
    ValueError naming the file and what does not match.
    """

    def __init__(self, checkpoint: str | Path | None = None) -> None:
        """Load ``checkpoint`` (a file, or a folder holding ``mappo.pt``)."""
        if checkpoint is None:
            raise ValueError("mappo needs checkpoint=PATH (e.g. checkpoints/mappo/table1-gp)")
        import torch

        self._torch = torch
        with torch.random.fork_rng(devices=[]):  # building the net leaves torch's RNG alone
            ck = read_mappo(checkpoint)
            self.path = ck["path"]
            self.config = ck["config"]
            self.actor = make_actor(*ck["actor_args"])
        self.actor.load_state_dict(ck["actor"])
        self.actor.eval()

    def reset(self, seed: int | None = None) -> None:
        """Nothing to forget (the action is the deterministic mean)."""

    def act(self, view: AgentView) -> np.ndarray:
        """The shared actor's mean action for this robot's observation."""
        obs = checked_observation(view, self.path, self.config)
        with self._torch.no_grad():
            a = self.actor(self._torch.as_tensor(obs[None, :]))[0].numpy()
        return a.astype(np.float32)


__all__ = ["MAPPO_FILE", "MAPPO_FORMAT", "MAPPOPursuer", "mappo_features", "read_mappo"]
