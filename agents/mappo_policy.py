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
    ACTOR_FORMAT,
    CheckpointError,
    actor_args,
    check_state_dict,
    checked_observation,
    read_checkpoint,
)
from agents.networks import make_actor
from pursuit_env import AgentView

MAPPO_FORMAT = "pursuit-mappo-1"
"""The format tag of a MAPPO checkpoint."""

MAPPO_FILE = "mappo.pt"
"""The checkpoint's file name inside a run folder."""


def read_mappo(path: str | Path, shipped: bool = False) -> dict[str, Any]:
    """Read and check a ``pursuit-mappo-1`` file as data only.

    ``path`` is the file or a folder holding ``mappo.pt``. With ``shipped=True`` a
    ``pursuit-actor-1`` file of method ``mappo`` (``agents/shipped``: the actor without
    its training state) is accepted too; its one actor is returned as ``actor``. Checks the format tag, the
    config's sizes (obs_dim fits n_pursuers' observation layout, hidden), the observation
    scale, the range-feature setting and the actor's keys, shapes, dtype and finiteness.
    Returns the dict with ``path`` (the file read) and ``actor_args`` (``make_actor``'s
    arguments) added. Raises CheckpointError naming the file and what is wrong.
    """
    p, ck, config = read_checkpoint(path, MAPPO_FILE, MAPPO_FORMAT, "mappo" if shipped else None)
    if ck.get("format") == ACTOR_FORMAT:  # a shipped file: its one actor
        if len(ck["actors"]) != 1:
            raise CheckpointError(f"checkpoint {p} holds {len(ck['actors'])} actors, not 1")
        ck["actor"] = ck["actors"][0]
    return _checked_actor(ck, config, p)


def _checked_actor(ck: dict[str, Any], config: dict[str, Any], p: Path) -> dict[str, Any]:
    obs_dim, hidden, scale, feats = actor_args(config, p)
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
            ck = read_mappo(checkpoint, shipped=True)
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


__all__ = ["MAPPO_FILE", "MAPPO_FORMAT", "MAPPOPursuer", "read_mappo"]
