"""Learned pursuers at execution: the MADDPG actor network and its checkpoint loader.

``training`` imports the network from here to train it; ``agents`` never imports
``training``, and torch is imported only when a learned policy is made. A checkpoint is
a ``torch.save`` dict with ``format`` ("pursuit-maddpg-1"), ``config`` (obs_dim,
n_pursuers, hidden, scenario, evader, ...) and ``actors`` (one state dict per pursuer).
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import numpy as np

from pursuit_env import AgentView, encode

FORMAT = "pursuit-maddpg-1"


def make_actor(obs_dim: int, hidden: int = 64) -> Any:
    """The actor: obs -> hidden -> hidden -> 2, tanh-bounded (torch.nn.Module)."""
    from torch import nn

    return nn.Sequential(
        nn.Linear(obs_dim, hidden),
        nn.ReLU(),
        nn.Linear(hidden, hidden),
        nn.ReLU(),
        nn.Linear(hidden, 2),
        nn.Tanh(),
    )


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
        self.actors = []
        for k, state in enumerate(ck["actors"]):
            net = make_actor(obs_dim, hidden)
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
        n = int(self.config["n_pursuers"])
        if view.n_pursuers != n:
            raise ValueError(
                f"checkpoint {self.path} was trained with n_pursuers={n}, the env has "
                f"{view.n_pursuers}"
            )
        obs = encode(view)
        if obs.shape[0] != int(self.config["obs_dim"]):
            raise ValueError(
                f"checkpoint {self.path} expects observations of size "
                f"{self.config['obs_dim']}, the env gives {obs.shape[0]}"
            )
        with self._torch.no_grad():
            a = self.actors[view.index](self._torch.as_tensor(obs[None, :]))[0].numpy()
        return a.astype(np.float32)
