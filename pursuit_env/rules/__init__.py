"""The env's rules, written once over ``(N, ...)`` arrays for every engine.

* ``Step``: what the rules read of N worlds after one step's physics
  (``pursuit_env.rules.step``);
* capture, escape, the episode outcome and a scenario's own ``Termination`` rules
  (``pursuit_env.rules.outcome``; their loop over worlds, ``pursuit_env.rules.kernels``);
* reward terms: ``RewardTerm`` and the built-in terms (``pursuit_env.rules.rewards``);
* ``settle``: one step's rules applied to N worlds, and each episode's ``Record``
  (``pursuit_env.rules.episode``);
* the infos and the global state (``pursuit_env.rules.infos``).

docs/architecture.md shows how to add a reward term or a termination rule.
"""

from pursuit_env.rules.episode import METRIC_KEYS, Record, Settled, metric_rows, settle
from pursuit_env.rules.infos import (
    EVADER_INFO_KEYS,
    INFO_KEYS,
    INT_INFO_KEYS,
    SCALAR_INFO_KEYS,
    info_arrays,
    state_vector,
    world_info,
)
from pursuit_env.rules.outcome import Termination, outside, rule_codes
from pursuit_env.rules.rewards import (
    BUILTIN_TERMS,
    Capture,
    Clearance,
    Collision,
    Encirclement,
    Escape,
    Exit,
    OwnProgress,
    Progress,
    Rewards,
    RewardTerm,
    default_terms,
    reward_terms,
)
from pursuit_env.rules.step import Step

__all__ = [
    "BUILTIN_TERMS",
    "EVADER_INFO_KEYS",
    "INFO_KEYS",
    "INT_INFO_KEYS",
    "METRIC_KEYS",
    "SCALAR_INFO_KEYS",
    "Capture",
    "Clearance",
    "Collision",
    "Encirclement",
    "Escape",
    "Exit",
    "OwnProgress",
    "Progress",
    "Record",
    "RewardTerm",
    "Rewards",
    "Settled",
    "Step",
    "Termination",
    "default_terms",
    "info_arrays",
    "metric_rows",
    "outside",
    "reward_terms",
    "rule_codes",
    "settle",
    "state_vector",
    "world_info",
]
