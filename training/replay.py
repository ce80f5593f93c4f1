"""A ring replay buffer of joint transitions (MADDPG's)."""

from __future__ import annotations

import numpy as np
import torch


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
