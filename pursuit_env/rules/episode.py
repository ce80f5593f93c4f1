"""One step's rules over N worlds: ``Record`` (what each episode keeps) and ``settle``.

After the physics and the metrics of a step, an engine fills a ``Step`` and calls
``settle``: the evaders' captures and escapes, the episode outcome
(``pursuit_env.rules.outcome``), the reward terms (``pursuit_env.rules.rewards``) and
every robot's terminated / truncated flags, the same code for one world or many.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from pursuit_env.outcome import Outcome
from pursuit_env.physics import CONTACT_KINDS
from pursuit_env.rules.kernels import fill_info, settle_worlds
from pursuit_env.rules.outcome import Termination, rule_codes
from pursuit_env.rules.rewards import Rewards
from pursuit_env.rules.step import Step

METRIC_KEYS = (
    "capture_distance",
    "encirclement_distance",
    "min_obstacle_distance",
    "min_pursuer_distance",
    "encircled",
)
"""The ``pursuit_env.metrics`` keys, in the order of the infos' first columns."""

SCALAR_INFO_KEYS: tuple[str, ...] = (
    *METRIC_KEYS,
    *(f"contacts_{kind}" for kind in CONTACT_KINDS),
    "contacts",
    "time",
    "outcome",
    "encirclement_time",
    "evaders_captured",
    "evaders_escaped",
    "captured_fraction",
)
"""The info keys holding one number per world, in the columns ``kernels.fill_info_row``
writes."""


def metric_rows(metrics: dict[str, Any], big: int) -> np.ndarray:
    """``(5, N)`` float64 of ``METRIC_KEYS``' values (arrays, or numbers for one world)."""
    return np.array([metrics[key] for key in METRIC_KEYS], np.float64).reshape(5, big)


def _counts(contacts: Any, big: int) -> np.ndarray:
    return np.asarray(contacts, np.float64).reshape(big, len(CONTACT_KINDS))


def _column(v: Any, big: int) -> np.ndarray:
    return np.asarray(v, np.float64).reshape(big)


class Record:
    """Each world's episode record: ``(N, m)`` per evader, ``(N,)`` per world.

    Attributes:
        captured, escaped: bool, the evaders captured / escaped so far.
        t_capture, t_encircle: each evader's capture time and first encirclement
            time [s] (``inf`` until then).
        first_enc: the episode's first encirclement time [s] (every evader in play
            inside the hull at once; ``inf`` until then).
        n_captured, n_escaped: ``(N,)`` int64, how many evaders were captured / escaped.
        outcome: int64 ``Outcome`` code.
    """

    def __init__(self, n_worlds: int, m: int, space_limit: Any = None) -> None:
        """An empty record of ``n_worlds`` worlds with ``m`` evaders each.

        ``space_limit``: the box (x0, y0, x1, y1) [m] an evader escapes by leaving, or
        None.
        """
        self.limit = np.array(() if space_limit is None else space_limit, np.float64)
        self.captured = np.zeros((n_worlds, m), bool)
        self.escaped = np.zeros((n_worlds, m), bool)
        self.t_capture = np.full((n_worlds, m), math.inf)
        self.t_encircle = np.full((n_worlds, m), math.inf)
        self.first_enc = np.full(n_worlds, math.inf)
        self.n_captured = np.zeros(n_worlds, np.int64)
        self.n_escaped = np.zeros(n_worlds, np.int64)
        self.outcome = np.zeros(n_worlds, np.int64)
        self.table = np.zeros((n_worlds, len(SCALAR_INFO_KEYS)))
        """The latest one-number infos of every world (``SCALAR_INFO_KEYS`` columns)."""

    def write_info(
        self, ks: np.ndarray, metrics: dict[str, Any], contacts: Any, n_contacts: Any, time: Any
    ) -> None:
        """Rows ``ks`` of ``table`` from the worlds' current values (after a reset).

        Arguments as ``settle``'s, and ``time``: ``(N,)`` episode time [s].
        """
        big = len(self.outcome)
        fill_info(
            np.asarray(ks, np.int64), metric_rows(metrics, big), _counts(contacts, big),
            _column(n_contacts, big), _column(time, big), self.outcome, self.first_enc,
            self.n_captured, self.n_escaped, self.captured.shape[1], self.table,
        )  # fmt: skip

    def reset(self, ks: np.ndarray | slice, de: np.ndarray, encircled: np.ndarray) -> None:
        """Worlds ``ks`` start an episode.

        ``de``: their evaders' d_e [m]; ``encircled``: the episode-level flag at the start.
        """
        self.captured[ks] = False
        self.escaped[ks] = False
        self.t_capture[ks] = math.inf
        self.t_encircle[ks] = np.where(de <= 0.0, 0.0, math.inf)
        self.first_enc[ks] = np.where(encircled, 0.0, math.inf)
        self.n_captured[ks] = 0
        self.n_escaped[ks] = 0
        self.outcome[ks] = Outcome.RUNNING


class Settled(NamedTuple):
    """What ``settle`` decided for a step (arrays, world axis first).

    Attributes:
        rewards: ``(N, n + m)`` float64, every robot's reward (0 out of play).
        terminated, truncated: ``(N,)`` bool, the world's episode ended / was cut.
        robot_terminated, robot_truncated: ``(N, n + m)`` bool, each robot's flags (an
            evader's part ends when it is captured or escapes; robots already out of
            play are terminated).
        leave: ``(N, m)`` bool, evaders whose part ended while their world's episode
            goes on: they leave the world.
    """

    rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    robot_terminated: np.ndarray
    robot_truncated: np.ndarray
    leave: np.ndarray


def settle(
    s: Step,
    rec: Record,
    rewards: Rewards,
    metrics: dict[str, Any],
    contacts: Any,
    n_contacts: Any,
    terminations: tuple[Termination, ...] = (),
) -> Settled:
    """Apply one step's rules to N worlds, updating ``rec`` and ``s`` (see the module).

    Args:
        s: the step (its ``captured``, ``escaped``, ``ended`` and ``outcome`` are set
            here).
        rec: the worlds' episode record.
        rewards: the reward terms and their kept values.
        metrics: the step's ``pursuit_env.metrics`` values (``(N,)`` arrays, or numbers
            for one world; ``encircled``: every evader in play inside the pursuers'
            hull).
        contacts: ``(N, K)`` contacts begun so far, by ``CONTACT_KINDS``.
        n_contacts: ``(N,)`` their total.
        terminations: the scenario's own episode-end rules.

    The infos after the step are then ``rec.table`` (``rules.infos``).
    """
    p = s.params
    cfg = p.config
    big, a = s.present.shape
    m = a - s.n
    codes = rule_codes(s, terminations) if terminations else np.zeros(big, np.int64)
    cap, esc = np.empty((big, m), bool), np.empty((big, m), bool)
    term, trunc = np.empty(big, bool), np.empty(big, bool)
    robot_term, robot_trunc = np.empty((big, a), bool), np.empty((big, a), bool)
    leave = np.empty((big, m), bool)
    rows = metric_rows(metrics, big)
    s.ended = settle_worlds(
        s.n, p.capture_radius, rec.limit, p.max_time,
        -1 if cfg.max_cycles is None else int(cfg.max_cycles), bool(cfg.end_on_contact),
        s.present, s.dc, s.de, s.positions, s.time, s.steps, s.new_contacts, rows[4] != 0.0,
        codes, rec.captured, rec.escaped, rec.t_capture, rec.t_encircle, rec.first_enc,
        rec.n_captured, rec.n_escaped, rec.outcome, cap, esc, term, trunc, robot_term,
        robot_trunc, leave, rows, _counts(contacts, big), _column(n_contacts, big), rec.table,
    )  # fmt: skip
    s.captured, s.escaped, s.outcome = cap, esc, rec.outcome
    return Settled(rewards(s), term, trunc, robot_term, robot_trunc, leave)
