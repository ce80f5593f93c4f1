"""The episode outcome codes reported in ``infos["outcome"]``.

Infos are numeric so that array-based RL clients (TorchRL, BenchMARL, batched envs) can
build fixed specs from them; the outcome is therefore an ``int``, one of ``Outcome``:

>>> from pursuit_env import Outcome
>>> Outcome(1).label
'captured'
>>> Outcome.from_label("timeout") == 3
True
"""

from __future__ import annotations

import enum


class Outcome(enum.IntEnum):
    """How an episode stands: the value of ``infos[agent]["outcome"]``."""

    RUNNING = 0
    """Not over yet."""
    CAPTURED = 1
    """d_c <= r_c (terminated)."""
    ESCAPED = 2
    """The evader's centre left the space limit (terminated)."""
    TIMEOUT = 3
    """``max_time`` or ``max_cycles`` reached (truncated)."""
    COLLIDED = 4
    """A pursuer began a contact with ``end_on_contact=True`` (terminated)."""

    @property
    def label(self) -> str:
        """The lower-case name ("running", "captured", ...), as in results files."""
        return self.name.lower()

    @classmethod
    def from_label(cls, label: str) -> Outcome:
        """The code of a lower-case name; ValueError naming the valid names otherwise."""
        try:
            return cls[str(label).upper()]
        except KeyError:
            names = [o.label for o in cls]
            raise ValueError(f"unknown outcome {label!r}; outcomes are {names}") from None


PURSUER_CONTACT_KEYS = (
    "contacts_pursuer_obstacle",
    "contacts_pursuer_pursuer",
    "contacts_pursuer_evader",
)
"""The info keys of the contacts a pursuer's body began (the evader's own do not count)."""


def pursuer_contacts(info: dict) -> int:
    """Contacts begun so far by pursuers' bodies (obstacles, teammates, the evader)."""
    return int(sum(info[k] for k in PURSUER_CONTACT_KEYS))


def is_success(info: dict) -> bool:
    """The success rule of every table: captured, and no pursuer contact at all."""
    return info["outcome"] == Outcome.CAPTURED and pursuer_contacts(info) == 0
