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

import copy
from collections import OrderedDict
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
from agents.networks import forward_rows, make_actor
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


_ACTORS: OrderedDict[tuple, tuple[str, dict[str, Any], Any]] = OrderedDict()
"""Loaded actors by (file, its size and modification time): policies of one file share one
(read-only) actor, so that ``act_many`` runs their robots in one call."""

_ACTORS_KEPT = 8
"""How many checkpoint files' actors stay loaded."""


def _file_key(checkpoint: str | Path) -> tuple | None:
    """(file, size, mtime) of the checkpoint file ``checkpoint`` names, or None if unknown."""
    p = Path(checkpoint)
    f = p / MAPPO_FILE if p.is_dir() else p
    try:
        st = f.stat()
    except OSError:
        return None  # read_mappo raises the error naming it
    return (str(f.resolve()), st.st_size, st.st_mtime_ns)


class MAPPOPursuer:
    """A trained MAPPO actor as a per-robot Policy (``make_policy("mappo", checkpoint=)``).

    Every robot runs the one shared actor on its own ``encode(view)`` and takes the
    Gaussian policy's mean (tanh-bounded, so within [-1, 1]). The checkpoint is read as
    data only and checked when the policy is made (``read_mappo``); every ``act`` checks
    the view against it (observation size, number of pursuers) and raises ValueError
    naming the file and what does not match. It drives the robot of the role it was
    trained for: a pursuer, or with an evader's checkpoint an evader.

    Policies made from the same file (unchanged on disk) share one actor, which is only
    read; a deep copy shares it too. ``act_many`` acts for many robots in one call.
    """

    def __init__(self, checkpoint: str | Path | None = None) -> None:
        """Load ``checkpoint`` (a file, or a folder holding ``mappo.pt``)."""
        if checkpoint is None:
            raise ValueError("mappo needs checkpoint=PATH (e.g. checkpoints/mappo/table1-gp)")
        import torch

        self._torch = torch
        key = _file_key(checkpoint)
        if key is not None and key in _ACTORS:
            _ACTORS.move_to_end(key)
            self.path, self.config, self.actor = _ACTORS[key]
            return
        with torch.random.fork_rng(devices=[]):  # building the net leaves torch's RNG alone
            ck = read_mappo(checkpoint, shipped=True)
            self.path = ck["path"]
            self.config = ck["config"]
            self.actor = make_actor(*ck["actor_args"])
        self.actor.load_state_dict(ck["actor"])
        self.actor.eval()
        self.actor.requires_grad_(False)
        if key is not None:
            _ACTORS[key] = (self.path, self.config, self.actor)
            while len(_ACTORS) > _ACTORS_KEPT:
                _ACTORS.popitem(last=False)

    def __reduce__(self) -> tuple[Any, tuple[str]]:
        """Pickled as its checkpoint file: unpickling loads that file (again, or cached).

        So a worker process of a split vector env gets the same actor.
        """
        return (type(self), (self.path,))

    def __deepcopy__(self, memo: dict) -> MAPPOPursuer:
        """A copy sharing the (read-only) actor: the copies act the same, and together."""
        new = copy.copy(self)
        memo[id(self)] = new
        return new

    def reset(self, seed: int | None = None) -> None:
        """Nothing to forget (the action is the deterministic mean)."""

    def actions(self, obs: np.ndarray) -> np.ndarray:
        """``(k, 2)`` float32 mean actions for ``(k, obs_dim)`` raw observations.

        Row i is the same, bit for bit, whatever the other rows (``forward_rows``).
        """
        with self._torch.no_grad():
            x = self._torch.as_tensor(np.asarray(obs, np.float32))
            return forward_rows(self.actor, x).numpy().astype(np.float32)

    def act(self, view: AgentView) -> np.ndarray:
        """The shared actor's mean action for this robot's observation."""
        return self.actions(checked_observation(view, self.path, self.config)[None, :])[0]

    @classmethod
    def act_many(cls, policies: list[MAPPOPursuer], views: list[AgentView]) -> np.ndarray:
        """``(len, 2)``: ``policies[i].act(views[i])`` for every i, bit for bit, in few calls.

        The policies sharing an actor run their rows through it in one call.
        """
        obs = [
            checked_observation(v, p.path, p.config) for p, v in zip(policies, views, strict=True)
        ]
        out = np.zeros((len(policies), 2), np.float32)
        groups: dict[int, list[int]] = {}
        for i, p in enumerate(policies):
            groups.setdefault(id(p.actor), []).append(i)
        for rows in groups.values():
            out[rows] = policies[rows[0]].actions(np.stack([obs[i] for i in rows]))
        return out


__all__ = ["MAPPO_FILE", "MAPPO_FORMAT", "MAPPOPursuer", "read_mappo"]
