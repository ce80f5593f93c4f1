"""Pursuit under limited sensing: success and capture time against the sensing range.

``python -m eval.sensing_sweep`` runs, for each scenario, method and seed, one episode
per sensing range (``limited_views=True``), one per position-noise level (full views)
and one per range at or below the safety bound (``pursuit_env.sensing``), writes every
episode to ``OUT/sensing_trials.csv``, prints the Markdown tables of docs/sensing.md and
draws ``docs/img/sensing_sweep.png``. Seeds are the episodes' ``reset`` seeds, so every
row can be re-run on its own.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

FIELDS = (
    "part", "scenario", "method", "evader", "n_pursuers", "seed", "sensing_range", "comm_range",
    "comm_hops", "position_noise", "outcome", "success", "capture_time", "contacts", "steps",
)  # fmt: skip
"""Columns of ``sensing_trials.csv`` (lengths m, times s)."""
METHODS = ("becbvc", "oavc")
"""Pursuer controllers compared (registered policy names)."""


def run_episode(env_kwargs: dict[str, Any], method: str, seed: int) -> dict[str, Any]:
    """One episode of ``method`` pursuers on ``env_kwargs`` from ``reset(seed=seed)``.

    Each pursuer acts on its own ``env.view`` (cut by the sensing options). This loop
    records outcomes only (no trajectory: ``eval.rollout`` records one, the world's true
    state from ``env.robot_state()``, when a path is wanted).

    Args:
        env_kwargs: ``parallel_env`` keywords (must set ``evader_policy``).
        method: a registered pursuer policy name.
        seed: the reset seed; the policies are reset with seeds derived from it.

    Returns:
        ``outcome``, ``success`` (``pursuit_env.is_success``), ``capture_time`` [s]
        (NaN unless captured), ``contacts`` (pursuer contacts) and ``steps``.
    """
    import pursuit_env
    from agents import make_policy
    from pursuit_env import is_success, pursuer_contacts

    env = pursuit_env.parallel_env(**env_kwargs)
    policies = {a: make_policy(method) for a in env.possible_agents}
    _, infos = env.reset(seed=seed)
    for k, a in enumerate(env.possible_agents):
        policies[a].reset(seed=seed * 1009 + k)
        if hasattr(policies[a], "record_trace"):
            policies[a].record_trace = False
    info = infos[env.agents[0]]
    steps = 0
    while env.agents:
        actions = {a: policies[a].act(env.view(a)) for a in env.agents}
        _, _, _, _, infos = env.step(actions)
        info = next(iter(infos.values()))
        steps += 1
    outcome = env.outcome
    return {
        "outcome": outcome,
        "success": bool(is_success(info)),
        "capture_time": float(info["time"]) if outcome == "captured" else math.nan,
        "contacts": int(pursuer_contacts(info)),
        "steps": steps,
    }


def specs(
    scenarios: Sequence[str],
    methods: Sequence[str],
    seeds: Sequence[int],
    ranges: Sequence[float],
    noises: Sequence[float],
    bound_ranges: Sequence[float],
    comm: tuple[float, int] | None,
    evader: str = "mcp",
    n_pursuers: int = 4,
    bound_noises: Sequence[float] = (),
) -> list[dict[str, Any]]:
    """The episodes of the sweep: one dict of keywords and labels each.

    ``part`` is ``"range"`` (``limited_views`` at each of ``ranges`` [m], ``inf`` for
    full views; with ``comm`` = (C [m], k) also B-ECBVC with that relay, method
    ``"becbvc+comm"``), ``"noise"`` (full views, ``position_noise`` in ``noises`` [m])
    or ``"bound"`` (B-ECBVC at each of ``bound_ranges`` [m], at or below the bound;
    ``"bound_noise"``: at each of them with each ``position_noise`` in ``bound_noises``).
    """
    out = []

    def add(part: str, sc: str, method: str, seed: int, r: float, c: float, k: int, s: float):
        kw: dict[str, Any] = {"scenario": sc, "n_pursuers": n_pursuers, "evader_policy": evader}
        if math.isfinite(r):
            kw.update(limited_views=True, sensing_range=r, comm_range=c, comm_hops=k)
        if s > 0:
            kw["position_noise"] = s
        out.append({
            "part": part, "scenario": sc, "method": method, "evader": evader, "seed": seed,
            "sensing_range": r, "comm_range": c, "comm_hops": k, "position_noise": s,
            "n_pursuers": n_pursuers, "kwargs": kw,
        })  # fmt: skip

    for sc in scenarios:
        for seed in seeds:
            for r in ranges:
                for m in methods:
                    add("range", sc, m, seed, r, 0.0, 1, 0.0)
                if comm is not None and math.isfinite(r):
                    add("range", sc, "becbvc+comm", seed, r, comm[0], comm[1], 0.0)
            for s in noises:
                for m in methods:
                    add("noise", sc, m, seed, math.inf, 0.0, 1, s)
            for r in bound_ranges:
                add("bound", sc, "becbvc", seed, r, 0.0, 1, 0.0)
                for s in bound_noises:
                    add("bound_noise", sc, "becbvc", seed, r, 0.0, 1, s)
    return out


def _run(spec: dict[str, Any]) -> dict[str, Any]:
    method = spec["method"].split("+")[0]
    res = run_episode(spec["kwargs"], method, spec["seed"])
    return {**{k: v for k, v in spec.items() if k != "kwargs"}, **res}


def _group(rows: list[dict[str, Any]], part: str, key: str) -> dict[tuple, list[dict]]:
    g: dict[tuple, list[dict]] = {}
    for r in rows:
        if r["part"] == part:
            g.setdefault((r["scenario"], r["method"], float(r[key])), []).append(r)
    return g


def _stats(rs: list[dict[str, Any]]) -> tuple[float, float, int, int]:
    """(success %, mean capture time of the captured [s], contacts, episodes)."""
    ok = [bool(r["success"]) for r in rs]
    tc = [float(r["capture_time"]) for r in rs if r["outcome"] == "captured"]
    return (
        100.0 * sum(ok) / len(ok),
        float(np.mean(tc)) if tc else math.nan,
        sum(int(r["contacts"]) for r in rs),
        len(rs),
    )


def _label(x: float) -> str:
    return "full" if math.isinf(x) else f"{x:g}"


def tables(rows: list[dict[str, Any]]) -> str:
    """The Markdown tables of docs/sensing.md from the episodes ``rows``.

    One row per sensing range (or noise level), one column per scenario and method:
    ``success % / mean capture time of the captured [s]``; then the pursuer contacts
    over all of that row's episodes (and, for the bound table, how many had any).
    """
    out = io.StringIO()
    for part, key, unit in (
        ("range", "sensing_range", "R [m]"),
        ("noise", "position_noise", "sigma [m]"),
        ("bound", "sensing_range", "R [m]"),
        ("bound_noise", "position_noise", "sigma [m] at R*"),
    ):
        g = _group(rows, part, key)
        if not g:
            continue
        cols = sorted({(sc, m) for sc, m, _ in g})
        xs = sorted({x for _, _, x in g})
        n = len(next(iter(g.values())))
        head = " | ".join(f"{sc} {m}" for sc, m in cols)
        out.write(f"\n{part}: success % / mean t_c [s] of the captured, {n} starts each\n\n")
        out.write(f"| {unit} | {head} | contacts (episodes with any) |\n")
        out.write("|---" * (len(cols) + 2) + "|\n")
        for x in xs:
            cells, contacts, hit = [], 0, 0
            for sc, m in cols:
                rs = g.get((sc, m, x), [])
                if not rs:
                    cells.append("")
                    continue
                ok, tc, c, _ = _stats(rs)
                contacts += c
                hit += sum(1 for r in rs if int(r["contacts"]) > 0)
                cells.append(f"{ok:.0f} / " + ("-" if math.isnan(tc) else f"{tc:.1f}"))
            out.write(f"| {_label(x)} | {' | '.join(cells)} | {contacts} ({hit}) |\n")
    return out.getvalue()


def read_csv(path: Path) -> list[dict[str, Any]]:
    """The episodes of a ``sensing_trials.csv`` (numbers parsed; data only)."""
    rows = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            for k in ("sensing_range", "comm_range", "position_noise", "capture_time"):
                r[k] = float(r[k])
            for k in ("seed", "comm_hops", "contacts", "steps", "n_pursuers"):
                r[k] = int(r[k])
            r["success"] = r["success"] == "True"
            rows.append(r)
    return rows


def figure(rows: list[dict[str, Any]], path: Path) -> None:
    """Success rate and mean capture time against the sensing range, written atomically.

    One column per scenario; full views are drawn at the right edge, past a dashed line.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pursuit_env.files import write_atomic

    g = _group(rows, "range", "sensing_range")
    scenarios = sorted({k[0] for k in g})
    methods = sorted({k[1] for k in g})
    finite = sorted({k[2] for k in g if math.isfinite(k[2])})
    full_x = max(finite) * 1.15 if finite else 1.0
    fig, axes = plt.subplots(2, len(scenarios), figsize=(5 * len(scenarios), 6.5), squeeze=False)
    for c, sc in enumerate(scenarios):
        for m in methods:
            pts = sorted((x, _stats(rs)) for (s, mm, x), rs in g.items() if s == sc and mm == m)
            if not pts:
                continue
            xs = [full_x if math.isinf(x) else x for x, _ in pts]
            (line,) = axes[0, c].plot(xs, [st[0] for _, st in pts], "o-", label=m)
            axes[1, c].plot(xs, [st[1] for _, st in pts], "o-", color=line.get_color(), label=m)
        for ax in axes[:, c]:
            if finite:
                ax.axvline(max(finite) * 1.075, color="0.7", ls="--", lw=0.8)
                ticks = [*finite, full_x]
                ax.set_xticks(ticks, [f"{t:g}" for t in finite] + ["full"])
            ax.grid(alpha=0.3)
        ev = rows[0]["evader"].upper() if rows else ""
        axes[0, c].set_title(f"{sc}, n = {rows[0]['n_pursuers'] if rows else '?'}, {ev} evader")
        axes[0, c].set_ylabel("success rate [%]")
        axes[0, c].set_ylim(-3, 103)
        axes[1, c].set_ylabel("mean capture time [s] (captured)")
        axes[1, c].set_xlabel("sensing range R [m]")
        axes[0, c].legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, buf.getvalue())


def write_csv(rows: list[dict[str, Any]], path: Path) -> None:
    """Every episode as one row of ``FIELDS``, written atomically."""
    from pursuit_env.files import write_atomic

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=FIELDS, extrasaction="ignore")
    w.writeheader()
    w.writerows(rows)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, buf.getvalue())


def _floats(text: str, name: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name} must be comma-separated numbers") from None


def main(argv: Sequence[str] | None = None) -> int:
    """The command line (``python -m eval.sensing_sweep --help``)."""
    from tqdm import tqdm

    ap = argparse.ArgumentParser(prog="python -m eval.sensing_sweep", description=__doc__)
    ap.add_argument("--scenarios", default="open,dense")
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--evader", default="mcp", help="registered evader policy")
    ap.add_argument("--seeds", type=int, default=20, help="seeds 0..N-1 per cell")
    ap.add_argument("--ranges", default="0.5,1,1.5,2,3,4,6,inf", help="sensing ranges [m]")
    ap.add_argument("--noises", default="0,0.02,0.05,0.1,0.2", help="position noise std [m]")
    ap.add_argument("--bound-ranges", default="0.05,0.15,0.3,bound", help="'bound': R*")
    ap.add_argument("--bound-noises", default="0.02,0.05,0.1", help="noise std at R* [m]")
    ap.add_argument("--comm", default="6,2", help="'C,k' relay for becbvc+comm; '' for none")
    ap.add_argument("--out", default="results/sensing", help="folder of the CSV")
    ap.add_argument("--figure", default="docs/img/sensing_sweep.png")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    ap.add_argument("--replot", metavar="CSV", help="tables and figure from a CSV, no runs")
    a = ap.parse_args(argv)
    import pursuit_env
    from pursuit_env.sensing import safe_sensing_range

    scenarios = [s for s in a.scenarios.split(",") if s]
    methods = [m for m in a.methods.split(",") if m]
    bound = {
        sc: safe_sensing_range(pursuit_env.parallel_env(scenario=sc).params) for sc in scenarios
    }
    bound_r = [b for b in a.bound_ranges.split(",") if b and b != "bound"]
    extra = "bound" in a.bound_ranges.split(",")
    comm = None
    if a.comm:
        c, k = a.comm.split(",")
        comm = (float(c), int(k))
    todo = specs(
        scenarios, methods, range(a.seeds), _floats(a.ranges, "--ranges"),
        _floats(a.noises, "--noises"), _floats(",".join(bound_r), "--bound-ranges"), comm,
        a.evader,
    )  # fmt: skip
    if extra:  # each scenario's own bound
        for sc in scenarios:
            todo += specs(
                [sc], [], range(a.seeds), [], [], [bound[sc]], None, a.evader,
                bound_noises=_floats(a.bound_noises, "--bound-noises"),
            )  # fmt: skip
    if a.replot:
        rows = read_csv(Path(a.replot))
    else:
        rows = [_run(s) for s in tqdm(todo, desc="episodes", unit="ep", disable=a.quiet)]
        write_csv(rows, Path(a.out) / "sensing_trials.csv")
    figure([r for r in rows if r["part"] == "range"], Path(a.figure))
    shown = dict.fromkeys(r["scenario"] for r in rows)  # the scenarios run, in order
    for sc in shown:
        shown[sc] = bound.get(sc) or safe_sensing_range(
            pursuit_env.parallel_env(scenario=sc).params
        )
    print("safety bound R* [m]: " + ", ".join(f"{sc} {b:.4g}" for sc, b in shown.items()))
    sys.stdout.write(tables(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
