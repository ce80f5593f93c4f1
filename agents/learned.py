"""The MADDPG pursuer at execution: the ``pursuit-maddpg-1`` checkpoint and its policy.

A MADDPG checkpoint (written by ``training.maddpg``) is a ``torch.save`` dict of tensors
and plain containers: ``format`` ("pursuit-maddpg-1"), ``config`` (obs_dim, n_pursuers,
hidden, obs_scale, ...), ``actors`` (one state dict of ``agents.networks.make_actor`` per
pursuer) and the resume state. It is read as data only and checked when a policy is made
(``agents.checkpoints``); errors are ``CheckpointError`` naming the file. torch is
imported only when a policy is made. See docs/checkpoints.md.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from agents.checkpoints import (
    CheckpointError,
    actor_args,
    check_state_dict,
    checked_observation,
    read_checkpoint,
)
from agents.networks import make_actor
from pursuit_env import AgentView

FORMAT = "pursuit-maddpg-1"
"""The format tag of a MADDPG training checkpoint."""


def read_maddpg(path: str | Path, shipped: bool = False) -> dict[str, Any]:
    """Read and check a ``pursuit-maddpg-1`` file (data only; see ``read_tensor_data``).

    ``path`` is the file or a folder holding ``maddpg.pt``. With ``shipped=True`` a
    ``pursuit-actor-1`` file of method ``maddpg`` (``agents/shipped``, no training state)
    is accepted too. Checks the format tag, the config's sizes, that there is one actor
    per pursuer, and each actor's keys, shapes, dtype and finiteness. Returns the dict
    with ``path`` (the file read) and ``actor_args`` (``make_actor``'s arguments:
    obs_dim, hidden, obs_scale, features) added. Raises CheckpointError naming the file
    and what is wrong.
    """
    p, ck, config = read_checkpoint(path, "maddpg.pt", FORMAT, "maddpg" if shipped else None)
    obs_dim, hidden, scale, feats = actor_args(config, p)
    n = config["n_pursuers"]
    actors = ck.get("actors")
    if not isinstance(actors, list):
        raise CheckpointError(f"checkpoint {p} has no list of actors")
    if len(actors) != n:
        raise CheckpointError(f"checkpoint {p} holds {len(actors)} actors for n_pursuers={n}")
    expected = make_actor(obs_dim, hidden, scale, feats).state_dict()
    for k, state in enumerate(actors):
        check_state_dict(state, expected, p, f"actor {k}")
    ck["path"] = str(p)
    ck["actor_args"] = (obs_dim, hidden, scale, feats)
    return ck


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Read a MADDPG checkpoint as data only (``read_maddpg``); errors name the file."""
    return read_maddpg(path)


class LearnedPursuer:
    """A trained MADDPG actor as a per-robot Policy (``make_policy("maddpg", checkpoint=)``).

    Each pursuer runs the actor trained for its index on ``encode(view)``. The
    checkpoint (a training one or a shipped actor file: the same actors, the same
    actions) is read as data only and checked when the policy is made (see
    ``read_maddpg``); the first ``act`` checks the view against it (observation size,
    number of pursuers) and raises ValueError naming the file and what does not match.
    """

    def __init__(self, checkpoint: str | Path | None = None) -> None:
        """Load ``checkpoint`` (``maddpg.pt``, its folder, or a shipped actor file)."""
        if checkpoint is None:
            raise ValueError(
                "maddpg needs checkpoint=PATH (e.g. checkpoints/maddpg/table1-gp); "
                "make_policy('maddpg') finds one (docs/checkpoints.md)"
            )
        import torch

        self._torch = torch
        with torch.random.fork_rng(devices=[]):  # building the nets leaves torch's RNG alone
            ck = read_maddpg(checkpoint, shipped=True)
            self.path = ck["path"]
            self.config = ck["config"]
            self.actors = []
            for k, state in enumerate(ck["actors"]):
                net = make_actor(*ck["actor_args"])
                try:
                    net.load_state_dict(state)
                except RuntimeError as exc:
                    raise CheckpointError(
                        f"checkpoint {self.path}: actor {k} does not fit: {exc}"
                    ) from None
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
