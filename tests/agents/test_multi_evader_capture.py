"""B-ECBVC against several evaders: zero contacts, and every evader captured in winnable starts.

`open` and `dense` with n = 8, m = 2 and n = 12, m = 3, against every evader policy: over
seeded configurations, no pursuer contact in any trial, and every evader captured in at
least 95 % of the winnable configurations (no evader with a straight escape,
``pursuit_env.metrics.straight_escape_exists``). The fast suite runs a seeded sample; the
full suite (``PURSUIT_FULL=1``) 40 configurations per cell, 640 trials.
"""

from __future__ import annotations

import pytest

from eval.grid import run_trial

EVADERS = ("random", "gp", "mcp", "pfp")
TEAMS = ((8, 2), (12, 3))
SCENARIOS = ("open", "dense")
RATE = 0.95


def _spec(scenario: str, n: int, m: int, evader: str, seed: int) -> dict:
    return {
        "method": "becbvc", "evader": evader, "scenario": scenario, "n_pursuers": n,
        "init": "any", "seed": seed, "env": {"n_evaders": m}, "method_kwargs": {},
        "evader_kwargs": {},
    }  # fmt: skip


def _check(rows: list[dict]) -> None:
    assert all(int(r["n_evaders"]) == int(rows[0]["n_evaders"]) for r in rows)
    assert sum(int(r["collisions"]) for r in rows) == 0, [
        (r["seed"], r["collisions"]) for r in rows if int(r["collisions"])
    ]
    win = [r for r in rows if int(r["escapable"]) == 0]
    assert len(win) >= len(rows) // 2  # the claim is about winnable starts: keep enough
    caught = [r for r in win if int(r["evaders_captured"]) == int(r["n_evaders"])]
    assert len(caught) >= RATE * len(win), [r["seed"] for r in win if r not in caught]


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize(("n", "m"), TEAMS)
@pytest.mark.parametrize("evader", EVADERS)
def test_several_evaders_sample(scenario, n, m, evader):
    seeds = (7,) if (n, m) == (12, 3) else (3, 11)
    _check([run_trial(_spec(scenario, n, m, evader, s)) for s in seeds])


@pytest.mark.full
@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize(("n", "m"), TEAMS)
@pytest.mark.parametrize("evader", EVADERS)
def test_several_evaders_full(scenario, n, m, evader):
    _check([run_trial(_spec(scenario, n, m, evader, s)) for s in range(40)])
