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


def metric_rows(metrics: dict[str, Any]) -> np.ndarray:
    """``(5, N)`` float64 of ``METRIC_KEYS``' ``(N,)`` arrays (what ``settle`` takes)."""
    return np.array([metrics[key] for key in METRIC_KEYS], np.float64)


class Record:
    """Each world's episode record, and the buffers the rules write each step.

    Attributes:
        captured, escaped: ``(N, m)`` bool, the evaders captured / escaped so far.
        t_capture, t_encircle: ``(N, m)`` each evader's capture time and first
            encirclement time [s] (``inf`` until then).
        first_enc: ``(N,)`` the episode's first encirclement time [s] (every evader in
            play inside the hull at once; ``inf`` until then).
        n_captured, n_escaped: ``(N,)`` int64, how many evaders were captured / escaped.
        outcome: ``(N,)`` int64 ``Outcome`` code.
        table: ``(N, len(SCALAR_INFO_KEYS))`` the latest one-number infos.
        evtable: ``(N, 4, m)`` the latest per-evader infos (``EVADER_INFO_KEYS``).
    """

    def __init__(self, params: Any, n_worlds: int) -> None:
        """An empty record of ``n_worlds`` worlds of ``params`` (resolved ``Params``).

        The arrays are views of a few packed ones (``kernels.settle_worlds`` takes those).
        """
        n, m = params.n_pursuers, params.n_evaders
        a = n + m
        cfg = params.config
        lim = () if params.space_limit is None else tuple(params.space_limit)
        cycles = -1 if cfg.max_cycles is None else cfg.max_cycles
        self.settings = np.array(
            [params.capture_radius, params.max_time, cycles, float(bool(cfg.end_on_contact)), *lim]
        )
        big = n_worlds
        self.times = np.full((big, 1 + 2 * m), math.inf)
        self.counts = np.zeros((big, 3), np.int64)
        self.flags = np.zeros((big, 2 * m), bool)
        self.table = np.zeros((big, len(SCALAR_INFO_KEYS)))
        self.evtable = np.zeros((big, 4, m))
        # what settle writes each step (Settled and the Step's flags are views of these)
        self.out = np.zeros((big, 3 * m + 2 + 2 * a), bool)
        self._views(n, m)
        self.no_codes = np.zeros(big, np.int64)

    def _views(self, n: int, m: int) -> None:
        """The named views of the packed arrays (rebuilt after a copy or unpickling)."""
        a = n + m
        self.n, self.m = n, m
        self.first_enc = self.times[:, 0]
        self.t_capture = self.times[:, 1 : 1 + m]
        self.t_encircle = self.times[:, 1 + m :]
        self.n_captured = self.counts[:, 0]
        self.n_escaped = self.counts[:, 1]
        self.outcome = self.counts[:, 2]
        self.captured = self.flags[:, :m]
        self.escaped = self.flags[:, m:]
        o = self.out
        self.cap_now, self.esc_now = o[:, :m], o[:, m : 2 * m]
        self.term, self.trunc = o[:, 2 * m], o[:, 2 * m + 1]
        b = 2 * m + 2
        self.robot_term, self.robot_trunc = o[:, b : b + a], o[:, b + a : b + 2 * a]
        self.leave = o[:, b + 2 * a :]

    _PACKED = ("settings", "times", "counts", "flags", "table", "evtable", "out", "no_codes")

    def __getstate__(self) -> dict[str, Any]:
        """The packed arrays only: a copy (deepcopy, pickle) rebuilds its views of them."""
        return {"n": self.n, "m": self.m, **{k: getattr(self, k) for k in self._PACKED}}

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Restore the packed arrays and rebuild the named views of them."""
        for k in self._PACKED:
            setattr(self, k, state[k])
        self._views(state["n"], state["m"])

    def write_info(
        self,
        ks: Any,
        metrics: np.ndarray,
        contacts: np.ndarray,
        time: np.ndarray,
        dc: np.ndarray,
        de: np.ndarray,
    ) -> None:
        """Rows ``ks`` of ``table`` and ``evtable`` from the worlds' values (after a reset).

        Arguments as ``settle``'s; ``time``: ``(N,)`` episode time [s]; ``dc``, ``de``:
        ``(N, m)`` each evader's d_c and d_e [m].
        """
        fill_info(
            np.asarray(ks, np.int64), metrics, contacts, time, self.times, self.counts, dc, de,
            self.table, self.evtable,
        )  # fmt: skip

    def reset(self, ks: Any, de: np.ndarray, encircled: np.ndarray) -> None:
        """Worlds ``ks`` start an episode.

        ``de``: their evaders' d_e [m]; ``encircled``: the episode-level flag at the start.
        """
        self.flags[ks] = False
        self.t_capture[ks] = math.inf
        self.t_encircle[ks] = np.where(de <= 0.0, 0.0, math.inf)
        self.first_enc[ks] = np.where(encircled, 0.0, math.inf)
        self.counts[ks] = 0
        self.out[ks] = False


class Settled(NamedTuple):
    """What ``settle`` decided for a step.

    The flags are views of the Record's buffers: read them before the next step, or copy.

    Attributes:
        rewards: ``(N, n + m)`` float64, every robot's reward (0 out of play; fresh).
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
    metrics: np.ndarray,
    contacts: np.ndarray,
    terminations: tuple[Termination, ...] = (),
) -> Settled:
    """Apply one step's rules to N worlds, updating ``rec`` and ``s`` (see the module).

    Args:
        s: the step (its ``captured``, ``escaped``, ``ended`` and ``outcome`` are set
            here).
        rec: the worlds' episode record.
        rewards: the reward terms and their kept values.
        metrics: ``(5, N)`` float64, the step's ``METRIC_KEYS`` values (``metric_rows``;
            ``encircled``: every evader in play inside the pursuers' hull).
        contacts: ``(N, K + 1)`` float64 contacts begun so far, by ``CONTACT_KINDS``,
            then their total.
        terminations: the scenario's own episode-end rules.

    The infos after the step are then ``rec.table`` and ``rec.evtable``
    (``rules.infos``).
    """
    codes = rule_codes(s, terminations) if terminations else rec.no_codes
    s.ended = settle_worlds(
        s.n, rec.settings, s.present, s.dc, s.de, s.positions, s.time, s.steps,
        s.new_contacts, metrics, contacts, codes, rec.times, rec.counts, rec.flags, rec.out,
        rec.table, rec.evtable,
    )  # fmt: skip
    s.captured, s.escaped, s.outcome = rec.cap_now, rec.esc_now, rec.outcome
    return Settled(rewards(s), rec.term, rec.trunc, rec.robot_term, rec.robot_trunc, rec.leave)
