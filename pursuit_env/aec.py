"""The AEC form of the env: PettingZoo's parallel-to-AEC conversion, checking each action.

PettingZoo's ``parallel_to_aec`` buffers every agent's action and hands the whole set
to the parallel env at the last agent's turn. A bad action buffered early (a NaN for
``pursuer_0``) then raises at the last agent's turn, and keeps raising on every retry
until ``reset``, since the bad action stays buffered. Here each action is checked at
its own agent's turn, before it is buffered: a refused action raises a ValueError
naming the agent, nothing is buffered, the turn stays with that agent and a valid
action can follow.
"""

from __future__ import annotations

from typing import Any

from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from pursuit_env.env import PursuitEvasionEnv


class CheckedParallelToAEC(parallel_to_aec_wrapper):
    """``parallel_to_aec_wrapper`` whose ``step`` checks the action before buffering it.

    Args:
        parallel_env: the pursuit-evasion ParallelEnv to convert.
    """

    def __init__(self, parallel_env: PursuitEvasionEnv) -> None:
        """Wrap ``parallel_env`` (see the class docstring)."""
        super().__init__(parallel_env)
        self._checked_env = parallel_env

    def step(self, action: Any) -> None:
        """Check the selected agent's ``action`` (unless it is done), then buffer it.

        Raises:
            ValueError: the action is not 2 finite numbers; nothing is buffered.
        """
        agent = self.agent_selection
        if not (self.terminations[agent] or self.truncations[agent]):
            self._checked_env.check_action(agent, action)
        super().step(action)


def aec_env(parallel_env: PursuitEvasionEnv) -> OrderEnforcingWrapper:
    """The AEC env of ``parallel_env``: checked conversion plus PettingZoo's order checks."""
    return OrderEnforcingWrapper(CheckedParallelToAEC(parallel_env))
