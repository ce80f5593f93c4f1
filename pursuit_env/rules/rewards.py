"""Reward terms: each one an object, the env's reward their sum.

A term reads the step (``pursuit_env.rules.Step``) and returns an array in one of three
shapes, by its ``kind``:

* ``"team"``: ``(N, m)``, one value per evader, zero-sum: the pursuers share the sum
  over the evaders in play, evader j gets minus its own value;
* ``"pursuer"``: ``(N, n)``, each pursuer's own value;
* ``"robot"``: ``(N, n + m)``, each robot's own value.

A term that pays for a change keeps a value from one step to the next: ``measure(s)``
returns it (at the reset and after every step), and ``value`` receives the value of the
step before (``before``) and of this one (``now``). Terms are summed in list order, the
terms of each kind first (the team terms per evader), then team + pursuer + robot;
agents out of play get 0.

The built-in terms, with the EnvConfig weight each takes:

=====================  =========  ===================  ==================================
term                   kind       weight               pays
=====================  =========  ===================  ==================================
``Progress``           team       ``reward_progress``  per metre d_c closed
``Encirclement``       team       ``reward_encirclement``  per metre max(d_e, 0) closed
``Capture``            team       ``reward_capture``   once, on the evader's capture
``Escape``             team       ``reward_escape``    minus once, on the evader's escape
``Exit``               team       ``reward_exit``      per metre the evader's distance to
                                                       the space limit's edge grew
                                                       (evader: per metre it closed)
``OwnProgress``        pursuer    ``reward_own_progress``  per metre the pursuer's own
                                                       distance to the nearest evader
                                                       in play closes
``Clearance``          pursuer    ``reward_clearance`` minus max(0, 1 - gap /
                                                       ``clearance_margin``) a step
``Collision``          robot      ``reward_collision`` minus per contact its body began
=====================  =========  ===================  ==================================

``default_terms(config)`` lists those with a non-zero weight, in that order. A config's
``reward_terms`` selects the list instead: each item a built-in term's name (it takes
its ``reward_<name>`` weight), ``"defaults"`` (every default term) or a ``RewardTerm``
object, e.g. ``reward_terms=("defaults", MyTerm(0.5))``. A scenario's ``reward_terms``
are added after the list (``reward_terms(params)``). docs/architecture.md shows how to
write one.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np

from pursuit_env.rules.kernels import combine_rewards
from pursuit_env.rules.step import Step

_NONE = np.zeros((0, 0))
"""No term of a kind (``combine_rewards``' empty argument)."""


def _as_2d(v: Any) -> np.ndarray:
    """A term sum as a C-contiguous float64 2-D array (what the kernel takes; None: none)."""
    if v is None:
        return _NONE
    if v.dtype == np.float64 and v.flags.c_contiguous:
        return v
    return np.ascontiguousarray(v, np.float64)


class RewardTerm:
    """One reward term (see the module): subclass it, set ``kind``, write ``value``.

    Args:
        weight: the term's weight (its value is multiplied by it, where the term says).
    """

    kind: ClassVar[str] = "robot"
    """``"team"`` ``(N, m)``, ``"pursuer"`` ``(N, n)`` or ``"robot"`` ``(N, n + m)``."""

    def __init__(self, weight: float = 1.0) -> None:
        """Keep the weight (a finite number)."""
        w = float(weight)
        if not math.isfinite(w):
            raise ValueError(f"{type(self).__name__}: weight must be finite, got {weight!r}")
        self.weight = w

    @property
    def name(self) -> str:
        """The term's name (its class name)."""
        return type(self).__name__

    def measure(self, s: Step) -> np.ndarray | None:
        """The value this term keeps for the next step (None: it keeps nothing).

        Called after the reset and after every step; a fresh array (not one of
        ``s``'s), world axis first.
        """
        return None

    def value(
        self, s: Step, before: np.ndarray | None, now: np.ndarray | None
    ) -> np.ndarray | None:
        """This step's values (shape by ``kind``; None: nothing this step).

        ``before``: ``measure`` of the step before (the reset's at the first step);
        ``now``: ``measure(s)``.
        """
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{self.name}({self.weight:g})"


class Progress(RewardTerm):
    """Team: ``weight`` per metre that each evader's d_c decreased in the step."""

    kind = "team"

    def measure(self, s: Step) -> np.ndarray:
        """Each evader's d_c [m]."""
        return s.dc.copy()

    def value(self, s: Step, before: Any, now: Any) -> np.ndarray:
        """``weight * (d_c before - d_c now)``."""
        return self.weight * (before - now)


class Encirclement(RewardTerm):
    """Team: ``weight`` per metre that each evader's max(d_e, 0) decreased in the step."""

    kind = "team"

    def measure(self, s: Step) -> np.ndarray:
        """Each evader's max(d_e, 0) [m]."""
        return np.maximum(s.de, 0.0)

    def value(self, s: Step, before: Any, now: Any) -> np.ndarray:
        """``weight * (max(d_e, 0) before - now)``."""
        return self.weight * (before - now)


class Capture(RewardTerm):
    """Team: ``weight`` once, at the step an evader is captured."""

    kind = "team"

    def value(self, s: Step, before: Any, now: Any) -> np.ndarray:
        """``weight`` where captured this step, else 0 (None: no capture or escape)."""
        return self.weight * s.captured if s.ended else None


class Escape(RewardTerm):
    """Team: ``-weight`` once, at the step an evader escapes (its bonus)."""

    kind = "team"

    def value(self, s: Step, before: Any, now: Any) -> np.ndarray:
        """``-weight`` where escaped this step, else 0 (None: no capture or escape)."""
        return -self.weight * s.escaped if s.ended else None


def exit_distances(positions: np.ndarray, box: Any) -> np.ndarray:
    """Distance [m] of each centre in ``positions`` to the space limit's nearest edge.

    ``positions`` ``(..., 2)`` [m], ``box`` (x_min, y_min, x_max, y_max) [m]; the result
    has shape ``positions.shape[:-1]``: positive inside, negative outside, zeros without
    a limit (``box`` None).
    """
    if box is None:
        return np.zeros(positions.shape[:-1])
    x, y = positions[..., 0], positions[..., 1]
    x0, y0, x1, y1 = box
    return np.minimum(np.minimum(x - x0, x1 - x), np.minimum(y - y0, y1 - y))


class Exit(RewardTerm):
    """Team: ``weight`` per metre each evader's distance to the space limit's edge grew.

    The evader gets minus that: a reward for heading out of the limit it escapes by
    leaving (shaping for a learned evader; 0 without a space limit). Potential-based,
    like ``Progress``.
    """

    kind = "team"

    def measure(self, s: Step) -> np.ndarray:
        """Each evader's distance [m] to the nearest edge of the space limit."""
        return exit_distances(s.positions[:, s.n :], s.params.space_limit)

    def value(self, s: Step, before: Any, now: Any) -> np.ndarray:
        """``weight * (exit distance now - before)``."""
        return self.weight * (now - before)


class OwnProgress(RewardTerm):
    """Pursuer: ``weight`` per metre its distance to the nearest evader in play closed."""

    kind = "pursuer"

    def measure(self, s: Step) -> np.ndarray:
        """``(N, n, m)`` pursuer-evader centre distances [m]."""
        return s.pair_distances().copy()

    def value(self, s: Step, before: Any, now: Any) -> np.ndarray:
        """``weight * (nearest before - nearest now)``, over the evaders in play now."""
        counted = s.counted[:, None]
        last = np.where(counted, before, math.inf).min(axis=2)
        cur = np.where(counted, now, math.inf).min(axis=2)
        return self.weight * (last - cur)


class Clearance(RewardTerm):
    """Pursuer: ``-weight * max(0, 1 - gap / margin)`` a step (``gap``: ``Step.gaps``).

    Args:
        weight: the penalty at contact.
        margin: the gap [m] below which it starts (> 0).
    """

    kind = "pursuer"

    def __init__(self, weight: float = 1.0, margin: float = 0.5) -> None:
        """Keep the weight and the margin [m]."""
        super().__init__(weight)
        if not (math.isfinite(margin) and margin > 0):
            raise ValueError(f"Clearance: margin must be a finite number > 0 [m], got {margin!r}")
        self.margin = float(margin)

    def value(self, s: Step, before: Any, now: Any) -> np.ndarray:
        """The penalty of each pursuer's gap this step."""
        return -self.weight * np.clip(1.0 - s.gaps() / self.margin, 0, 1)


class Collision(RewardTerm):
    """Robot: ``-weight`` per contact its body began in the step."""

    kind = "robot"

    def value(self, s: Step, before: Any, now: Any) -> np.ndarray:
        """``-weight * contacts begun`` (None: no contact began)."""
        if not np.count_nonzero(s.new_contacts):
            return None
        return -self.weight * s.new_contacts


BUILTIN_TERMS: dict[str, type[RewardTerm]] = {
    "progress": Progress,
    "encirclement": Encirclement,
    "capture": Capture,
    "escape": Escape,
    "exit": Exit,
    "own_progress": OwnProgress,
    "clearance": Clearance,
    "collision": Collision,
}
"""The built-in terms by name; each one's weight is the EnvConfig field ``reward_<name>``."""


def default_terms(config: Any) -> list[RewardTerm]:
    """The built-in terms with a non-zero weight in ``config``, in the module's order."""
    out: list[RewardTerm] = []
    for name, cls in BUILTIN_TERMS.items():
        w = getattr(config, f"reward_{name}")
        if not w:
            continue
        if cls is Clearance:
            out.append(Clearance(w, config.clearance_margin))
        else:
            out.append(cls(w))
    return out


def check_terms(terms: Any, where: str, names: bool = False) -> tuple[Any, ...]:
    """``terms`` as a tuple; ValueError naming ``where`` and the bad item otherwise.

    Items are RewardTerm objects, or with ``names`` also a built-in term's name or
    ``"defaults"``.
    """
    if isinstance(terms, (str, bytes)) or not isinstance(terms, Sequence):
        raise ValueError(f"{where} must be a list of reward terms, got {terms!r}")
    valid = ["defaults", *BUILTIN_TERMS]
    for t in terms:
        if names and isinstance(t, str):
            if t not in valid:
                raise ValueError(f"{where}: unknown term name {t!r}; names are {valid}")
            continue
        if not isinstance(t, RewardTerm):
            what = f"a RewardTerm or one of {valid}" if names else "a RewardTerm"
            raise ValueError(
                f"{where}: {t!r} is not {what} (subclass pursuit_env.rules.RewardTerm)"
            )
        if t.kind not in ("team", "pursuer", "robot"):
            raise ValueError(f"{where}: {t!r} has kind {t.kind!r}; kinds: team, pursuer, robot")
    return tuple(terms)


def reward_terms(params: Any) -> tuple[RewardTerm, ...]:
    """The terms in force.

    The config's ``reward_terms`` (or ``default_terms``), then the scenario's own.
    """
    cfg = params.config
    chosen = ("defaults",) if cfg.reward_terms is None else cfg.reward_terms
    out: list[RewardTerm] = []
    defaults = default_terms(cfg)
    for item in chosen:
        if item == "defaults":
            out.extend(defaults)
        elif isinstance(item, str):
            w = getattr(cfg, f"reward_{item}")
            cls = BUILTIN_TERMS[item]
            out.append(Clearance(w, cfg.clearance_margin) if cls is Clearance else cls(w))
        else:
            out.append(item)
    return (*out, *params.scenario.reward_terms)


class Rewards:
    """The terms of N worlds with the values they keep between steps.

    Args:
        terms: the reward terms.
    """

    def __init__(self, terms: Sequence[RewardTerm]) -> None:
        """Keep the terms; nothing is measured before the first ``reset``."""
        self.terms = tuple(terms)
        self.kept: list[np.ndarray | None] = [None] * len(self.terms)
        self._keeps = tuple(type(t).measure is not RewardTerm.measure for t in self.terms)
        """Whether each term keeps a value (its class writes ``measure``)."""

    def reset(self, s: Step, ks: np.ndarray | None = None) -> None:
        """Measure the kept values of worlds ``ks`` (None: all) at their episode's start."""
        for i, term in enumerate(self.terms):
            v = term.measure(s)
            if v is None:
                continue
            old = self.kept[i]
            if ks is None or old is None or old.shape != v.shape:
                self.kept[i] = v
            else:
                old[ks] = v[ks]

    def __call__(self, s: Step) -> np.ndarray:
        """``(N, n + m)`` float64: every robot's reward of step ``s`` (0 out of play)."""
        big, a = s.present.shape
        want = {"team": (big, s.m), "pursuer": (big, s.n), "robot": (big, a)}
        sums: dict[str, Any] = {}
        kept = self.kept
        for i, term in enumerate(self.terms):
            if self._keeps[i]:
                now = term.measure(s)
                v = term.value(s, kept[i], now)
                kept[i] = now
            else:
                v = term.value(s, None, None)
            if v is None:
                continue
            kind = term.kind
            if getattr(v, "shape", None) != want[kind]:
                raise ValueError(
                    f"reward term {term!r} ({kind}) returned shape {np.shape(v)}, "
                    f"expected {want[kind]}"
                )
            acc = sums.get(kind)
            sums[kind] = v if acc is None else acc + v
        out = np.empty((big, a))
        combine_rewards(
            s.n, _as_2d(sums.get("team")), _as_2d(sums.get("pursuer")),
            _as_2d(sums.get("robot")), s.present, out,
        )  # fmt: skip
        return out
