"""Judge a learned evader against scripted pursuers over seeded episodes.

Usage: ``python examples/evader_eval.py --checkpoint runs/evader-becbvc [--opponent becbvc]
[--seeds 100] [--scenario two_obstacles] [--pursuers 3] [--max-time 300]``.

The checkpoint is a MAPPO run folder (or its ``mappo.pt``) trained with ``pursuit-train
--algo mappo --role evader``; its actor's mean action drives ``evader_0`` of
``parallel_env(pursuer_policy=OPPONENT)``, episodes seeded 0 .. seeds - 1 (Table I's
configuration by default). Printed: the outcomes, the pursuers' contacts, how many starts
were escapable (a straight run out of the space limit that no pursuer can intercept,
``pursuit_env.metrics.escapable``, as ``pursuit-eval`` counts them), the seeds
of the escapes from starts that were not escapable, and the mean capture time [s].
"""

from __future__ import annotations

import argparse

import numpy as np
from tqdm import tqdm

import pursuit_env
from agents import make_policy
from pursuit_env.metrics import escapable as starts_escapable


def judge(
    checkpoint: str, opponent: str, seeds: int, scenario: str, pursuers: int, max_time: float
) -> dict[str, object]:
    """The outcomes of ``seeds`` episodes (see the module docstring); times in s."""
    pol = make_policy("mappo", checkpoint=checkpoint)
    env = pursuit_env.parallel_env(
        scenario=scenario, n_pursuers=pursuers, pursuer_policy=opponent, max_time=max_time
    )
    outcomes: dict[str, int] = {}
    contacts, escapable, won, times = 0, 0, [], []
    for s in tqdm(range(seeds), desc="episodes", unit="ep"):
        env.reset(seed=s)
        p = env.unwrapped.params
        e = starts_escapable(p, env.robot_state()[0])
        escapable += bool(e)
        info: dict = {}
        while env.agents:
            infos = env.step({"evader_0": pol.act(env.view("evader_0"))})[4]
            info = infos.get("evader_0", info)
        outcomes[env.outcome] = outcomes.get(env.outcome, 0) + 1
        contacts += pursuit_env.pursuer_contacts(info)
        if env.outcome == "captured":
            times.append(float(info["time"]))
        elif env.outcome == "escaped" and not e:
            won.append(s)
    return {
        "outcomes": outcomes,
        "pursuer_contacts": contacts,
        "escapable_starts": escapable,
        "escapes_from_non_escapable": won,
        "mean_capture_time": float(np.mean(times)) if times else float("nan"),
    }


def main() -> None:
    """Parse the flags, judge, print."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", required=True, help="MAPPO evader run folder or mappo.pt")
    ap.add_argument("--opponent", default="becbvc", help="the pursuers' registered policy")
    ap.add_argument("--seeds", type=int, default=100, help="episodes, seeded 0 .. seeds - 1")
    ap.add_argument("--scenario", default="two_obstacles", help="scenario name or file")
    ap.add_argument("--pursuers", type=int, default=3, help="number of pursuers")
    ap.add_argument("--max-time", type=float, default=300.0, help="episode limit [s]")
    a = ap.parse_args()
    res = judge(a.checkpoint, a.opponent, a.seeds, a.scenario, a.pursuers, a.max_time)
    for key, value in res.items():
        print(f"{key}: {value}")


if __name__ == "__main__":
    main()
