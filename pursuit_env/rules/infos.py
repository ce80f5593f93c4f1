"""The env's infos and global state over N worlds, written once for every engine.

Every ``infos[agent]`` holds ``INFO_KEYS`` at the reset and at every step, all numeric:
``capture_distance`` d_c, ``encirclement_distance`` d_e, ``min_obstacle_distance`` D_o,
``min_pursuer_distance`` D_p [m] (``pursuit_env.metrics``; with several evaders d_c and
d_e are the largest over the evaders in play), ``encircled`` (0 / 1), the contacts begun
so far by pair kind and their total ``contacts``, ``time`` [s], ``outcome`` (an
``Outcome`` code), ``encirclement_time`` t_e [s] (``inf`` until first encircled),
``evaders_captured``, ``evaders_escaped`` (counts), ``captured_fraction``, and per evader
(``EVADER_INFO_KEYS``, ``(m,)`` float64) ``evader_capture_distance``,
``evader_encirclement_distance``, ``evader_capture_time`` and
``evader_encirclement_time`` (``inf`` until reached).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pursuit_env.physics import CONTACT_KINDS
from pursuit_env.rules.episode import METRIC_KEYS, SCALAR_INFO_KEYS, Record

EVADER_INFO_KEYS: tuple[str, ...] = (
    "evader_capture_distance",
    "evader_encirclement_distance",
    "evader_capture_time",
    "evader_encirclement_time",
)
"""The info keys holding one float64 per evader: ``(m,)`` arrays, by evader index."""

INFO_KEYS: tuple[str, ...] = (*SCALAR_INFO_KEYS, *EVADER_INFO_KEYS)
"""The keys of every ``infos[agent]``, at reset and at every step."""

INT_INFO_KEYS: tuple[str, ...] = (
    "encircled",
    *(f"contacts_{kind}" for kind in CONTACT_KINDS),
    "contacts",
    "outcome",
    "evaders_captured",
    "evaders_escaped",
)
"""The info keys whose values are integers (flags, counts, the ``Outcome`` code)."""


_INT_COLUMNS = np.array([SCALAR_INFO_KEYS.index(k) for k in INT_INFO_KEYS])
_INT_COLUMNS_LIST = _INT_COLUMNS.tolist()
assert SCALAR_INFO_KEYS[: len(METRIC_KEYS)] == METRIC_KEYS
assert EVADER_INFO_KEYS == (  # world_info's and fill_info_row's order
    "evader_capture_distance",
    "evader_encirclement_distance",
    "evader_capture_time",
    "evader_encirclement_time",
)


def info_arrays(rec: Record) -> dict[str, np.ndarray]:
    """Every world's infos: key -> ``(N,)`` array (``(N, m)`` for ``EVADER_INFO_KEYS``).

    From ``rec.table`` and ``rec.evtable`` (written by ``settle`` and
    ``Record.write_info``). Integer keys (``INT_INFO_KEYS``) are int64, the others
    float64 (fresh arrays).
    """
    cols = list(rec.table.T.copy())  # one copy: a contiguous (N,) row per key
    ints = rec.table[:, _INT_COLUMNS].T.astype(np.int64)
    for c, col in zip(_INT_COLUMNS_LIST, ints, strict=True):
        cols[c] = col
    cols.extend(rec.evtable.transpose(1, 0, 2).copy())
    return dict(zip(INFO_KEYS, cols, strict=True))  # SCALAR_INFO_KEYS, EVADER_INFO_KEYS


def world_info(rec: Record, k: int = 0) -> dict[str, Any]:
    """World ``k``'s info dict (``info_arrays``' values): Python numbers, ``(m,)`` arrays."""
    row = rec.table[k].tolist()
    for c in _INT_COLUMNS_LIST:
        row[c] = int(row[c])
    out: dict[str, Any] = dict(zip(SCALAR_INFO_KEYS, row, strict=True))
    per = rec.evtable[k].copy()  # one array, four (m,) rows of it
    out["evader_capture_distance"] = per[0]
    out["evader_encirclement_distance"] = per[1]
    out["evader_capture_time"] = per[2]
    out["evader_encirclement_time"] = per[3]
    return out  # SCALAR_INFO_KEYS then EVADER_INFO_KEYS: INFO_KEYS' order


def state_vector(
    positions: np.ndarray,
    velocities: np.ndarray,
    accelerations: np.ndarray,
    present: np.ndarray,
    centre: np.ndarray,
    mover_offsets: np.ndarray,
    time_fraction: np.ndarray,
    n_pursuers: int,
) -> np.ndarray:
    """``(N, state_dim)`` float32 global state for centralised critics.

    Every robot's position relative to the spawn box centre [m], velocity [m/s] and
    acceleration [m/s^2], the moving obstacles' offsets [m] ``(N, 2 M)`` and time /
    max_time. With several evaders the rows of robots out of play are zeros and one
    presence flag per evader (1.0 in play) follows.
    """
    big = len(positions)
    rel = positions - centre
    vel, acc = velocities, accelerations
    m = positions.shape[1] - n_pursuers
    parts = []
    if m > 1:
        gone = ~present[..., None]
        if gone.any():
            rel = np.where(gone, 0.0, rel)
            vel = np.where(gone, 0.0, vel)
            acc = np.where(gone, 0.0, acc)
    parts = [
        rel.reshape(big, -1),
        vel.reshape(big, -1),
        acc.reshape(big, -1),
        mover_offsets.reshape(big, -1),
        np.asarray(time_fraction, float).reshape(big, 1),
    ]
    if m > 1:
        parts.append(present[:, n_pursuers:].astype(float))
    return np.concatenate(parts, axis=1).astype(np.float32)
