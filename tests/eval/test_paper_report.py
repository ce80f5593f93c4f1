"""The paper report's discussion follows the rows of the run (eval.paper.discussion)."""

import math

import pytest

from eval import paper
from eval.grid import COLUMNS
from eval.paper import discussion, experiments


def _row(method, evader, seed, *, scenario="open", n=4, init="any", outcome="captured",
         tc=10.0, te=math.nan, do=1.0, dp=2.0, collisions=0, escapable=0, success=None):  # fmt: skip
    """One ``trials.csv`` row as ``read_trials`` returns it (every value a string)."""
    if success is None:
        success = outcome == "captured" and collisions == 0
    values = {
        "method": method, "evader": evader, "scenario": scenario, "n_pursuers": n,
        "init": init, "seed": seed, "outcome": outcome, "success": int(success),
        "capture_time": tc if outcome == "captured" else math.nan, "encirclement_time": te,
        "min_obstacle_distance": do, "min_pursuer_distance": dp, "collisions": collisions,
        "steps": 100, "escapable": escapable, "wall_time": 0.1, "n_evaders": 1,
        "evaders_captured": int(outcome == "captured"),
        "captured_fraction": float(outcome == "captured"),
    }  # fmt: skip
    assert list(values) == COLUMNS
    return {
        k: ("nan" if isinstance(v, float) and math.isnan(v) else str(v)) for k, v in values.items()
    }


def _mixed(k, trials):
    return "encircled" if k < trials / 2 else "not_encircled"


def fake_run():
    """Rows for every experiment, with numbers unlike those of any published report."""
    res = {}
    res["fig5_7"] = [
        _row("becbvc", e, 8, scenario="dense", init="not_encircled", tc=t, do=0.71, dp=1.4 + k)
        for k, (e, t) in enumerate({"mcp": 65.0, "gp": 90.0, "pfp": 85.5}.items())
    ]
    res["fig8a"] = [
        _row(
            "becbvc",
            e,
            k,
            init=_mixed(k, 4),
            tc=t0 + (20 if k >= 2 else 0) + 2 * k,
            te=0.0 if k < 2 else math.nan,
        )
        for e, t0 in {"random": 5.0, "gp": 12.0, "mcp": 15.0, "pfp": 14.0}.items()
        for k in range(4)
    ]
    res["fig8b"] = [
        _row(
            "becbvc",
            "mcp",
            k,
            scenario="dense",
            n=n,
            do=0.7 - n / 100 + k / 10,
            dp=1.5 - n / 50 + k / 10,
        )
        for n in (4, 6, 8, 10)
        for k in range(3)
    ]
    # Fig. 9: 6 encircled and 6 non-encircled starts; seeds 9-11 escapable
    res["fig9"] = [
        _row(
            "becbvc",
            "pfp",
            k,
            init=_mixed(k, 12),
            escapable=int(k >= 9),
            tc=8.0 + k,
            outcome="captured" if k != 11 else "escaped",
        )
        for k in range(12)
    ] + [
        _row(
            "sh",
            "pfp",
            k,
            init=_mixed(k, 12),
            escapable=int(k >= 9),
            tc=9.0 + k,
            outcome="captured" if k < 8 else "escaped",
        )
        for k in range(12)
    ]
    res["fig10"] = [
        _row(
            m,
            "mcp",
            k,
            init=_mixed(k, 8),
            tc=30.0 + k,
            te=1.0 if (m == "am" and k == 5) else math.nan,
            outcome="escaped" if (m == "am" and k >= 4) else "captured",
        )
        for m in ("becbvc", "am")
        for k in range(8)
    ]
    # Table I: 10 configurations, seed 3 escapable; B-ECBVC loses it to GP, and seed 7 to PFP
    t1 = []
    for e in ("random", "gp", "mcp", "pfp"):
        for k in range(10):
            lost = (e == "gp" and k == 3) or (e == "pfp" and k == 7)
            t1.append(_row("becbvc", e, k, scenario="two_obstacles", n=3, escapable=int(k == 3),
                           outcome="escaped" if lost else "captured", tc=20.0 + k))  # fmt: skip
            # MADDPG: succeeds in the first 3 + (evader index) seeds; touches in seed 9
            wins = 3 + ("random", "gp", "mcp", "pfp").index(e)
            t1.append(_row("maddpg", e, k, scenario="two_obstacles", n=3, escapable=int(k == 3),
                           outcome="captured" if k < wins or k == 9 else "timeout",
                           collisions=2 if k == 9 else 0))  # fmt: skip
    res["table1"] = t1
    res["table1_nolimit"] = [
        _row("becbvc", e, k, scenario="two_obstacles", n=3, tc=150.0 + k if k in (3, 7) else 20.0)
        for e in ("random", "gp", "mcp", "pfp")
        for k in range(10)
    ]
    res["fig12"] = [
        _row("becbvc", "mcp", k, scenario="corridor", n=3, tc=40.0 + k) for k in range(10)
    ] + [
        _row("oavc", "mcp", k, scenario="corridor", n=3, outcome="timeout" if k < 3 else "captured")
        for k in range(10)
    ]
    return res


def _text(res):
    """The discussion with its line breaks undone (textwrap may break anywhere)."""
    return " ".join(discussion(res).split())


def _bullet(text, title):
    """The bullet that starts with ``**title``."""
    start = text.index(f"* **{title}")
    end = text.find("* **", start + 1)
    return text[start : end if end >= 0 else None]


def test_every_bullet_carries_the_rows_numbers():
    t = _text(fake_run())
    fig5 = _bullet(t, "Fig. 5")
    assert "MCP 65.0 s, GP 90.0 s, PFP 85.5 s" in fig5
    assert "longer for GP and PFP, shorter for MCP" in fig5
    assert "min D_o 0.71 m, min D_p 1.40 m" in fig5 and "hold throughout" in fig5
    fig8a = _bullet(t, "Fig. 8a")
    assert "captures 16 of 16" in fig8a
    assert "6–16 s from encircled and 30–40 s from non-encircled" in fig8a
    assert "Of the 8 captures from non-encircled starts, 8 came with no encirclement" in fig8a
    table = _bullet(t, "Table I")
    assert "1 of the 10 configurations (seed 3) is *escapable*" in table
    assert "B-ECBVC loses it against GP" in table
    assert "over the other 9" in table.lower() and "100 / 100 / 100 / 89 %" in table
    assert "below the paper's against PFP" in table
    assert "seed 3 against GP captured at t_c = 153.0 s" in table
    fig9 = _bullet(t, "Fig. 9")
    assert "6 starting encircled and 6 not" in fig9
    assert "from non-encircled starts B-ECBVC 5/6 vs SH 2/6 (winnable 3/3 vs 2/3" in fig9
    assert "B-ECBVC beats SH" in fig9
    assert "radial run" not in fig9  # SH does not beat B-ECBVC here: no explanation of it
    fig10 = _bullet(t, "Fig. 10")
    assert "from non-encircled starts B-ECBVC 4/4 vs AM 0/4" in fig10
    assert "AM encircles the evader in 1 of 4 runs, B-ECBVC in 0 of 4" in fig10
    learned = _bullet(t, "Learned baselines")
    assert "(Table I, 10 seeds)" in learned
    # successes in seeds k < 3, 4, 5, 6 (seed 9 is captured after a contact): 30 / 40 / 50 / 60 %
    assert "our MADDPG succeeds in 30 / 40 / 50 / 60 %" in learned
    assert "captures 4 / 5 / 6 / 7 of 10 / 10 / 10 / 10 (1 / 1 / 1 / 1 of them after" in learned
    assert "B-ECBVC 0, MADDPG 8" in learned and "guarantee" in learned
    fig12 = _bullet(t, "Fig. 12")
    assert "OAVC (our reconstruction) fails in 3 of 10 runs (timeout 3)" in fig12
    assert "B-ECBVC in 0 of 10 runs (mean t_c 44.5 s): B-ECBVC beats OAVC" in fig12
    fig8b = _bullet(t, "Fig. 8b")
    assert "min D_o is 0.66 / 0.64 / 0.62 / 0.60 m" in fig8b
    assert "min D_p 1.42 / 1.38 / 1.34 / 1.30 m for n = 4 / 6 / 8 / 10" in fig8b
    assert "above r_i and 2 r_i in every trial; neither grows with n" in fig8b


def test_the_papers_numbers_stay_labelled_and_ours_are_not_hand_typed():
    t = _text(fake_run())
    for claim in ("MCP 80.16 s, GP 55.20 s, PFP 78.00 s", "the paper's: 100 / 100 / 100 / 90 %",
                  "the paper's MADDPG: 100 / 80 / 35 / 25 %", "8.50 s against SH's 9.26 s",
                  "t_c = 28.8 s"):  # fmt: skip
        assert claim in t
    # the figures the old hand-typed discussion held, which these rows contradict
    for stale in ("72.0 s", "102.0 s", "98.4 s", "seed 12", "8/20", "18/20", "18 to 6",
                  "77 / 41", "46 / 25", "7 of 20", "11–17 s", "14–34 s", "earlier runs",
                  "corrections"):  # fmt: skip
        assert stale not in t, stale


def _set(rows, match, **values):
    hit = [r for r in rows if all(r[k] == str(v) for k, v in match.items())]
    assert hit, match
    for r in hit:
        r.update({k: str(v) for k, v in values.items()})


def test_a_changed_row_changes_the_text():
    res = fake_run()
    base = _text(res)
    _set(res["fig5_7"], {"evader": "mcp"}, capture_time=81.25)
    t = _text(res)
    assert "MCP 81.2 s" in t and "MCP 65.0 s" not in t
    assert "longer for MCP, GP and PFP" in t
    assert t != base

    # SH wins from non-encircled starts: the verdict turns, and PFP's radial run is explained
    for k in range(6, 12):
        _set(res["fig9"], {"method": "sh", "seed": k}, outcome="captured", success=1,
             capture_time=20.0)  # fmt: skip
        _set(res["fig9"], {"method": "becbvc", "seed": k}, outcome="escaped", success=0)
    fig9 = _bullet(_text(res), "Fig. 9")
    assert "B-ECBVC 0/6 vs SH 6/6" in fig9 and "B-ECBVC trails SH" in fig9
    assert "radial run" in fig9

    # a margin below r_i, and D_p growing with n
    _set(res["fig8b"], {"n_pursuers": 6, "seed": 0}, min_obstacle_distance=0.25)
    _set(res["fig8b"], {"n_pursuers": 10, "seed": 0}, min_pursuer_distance=1.6)
    fig8b = _bullet(_text(res), "Fig. 8b")
    assert "at or below them in 1 of 12 trials" in fig8b
    assert "min D_o grows with n and min D_p grows with n, unlike the paper" in fig8b

    # OAVC captures as often as B-ECBVC: no "as in the paper"
    _set(res["fig12"], {"method": "oavc"}, outcome="captured", success=1, capture_time=50.0)
    fig12 = _bullet(_text(res), "Fig. 12")
    assert "B-ECBVC ties OAVC" in fig12 and "as in the paper" not in fig12

    # no escapable configuration in Table I
    _set(res["table1"], {"seed": 3}, escapable=0)
    table = _bullet(_text(res), "Table I")
    assert "none of the 10 configurations is escapable" in table
    assert "over the 10, b-ecbvc succeeds" in table.lower()


def test_an_experiment_not_run_has_no_bullet():
    res = fake_run()
    full = _text(res)
    for title in ("Fig. 5", "Fig. 8a", "Table I", "Fig. 9", "Fig. 10", "Learned", "Fig. 12",
                  "Fig. 8b"):  # fmt: skip
        assert f"* **{title}" in full
    del res["fig9"]
    t = _text(res)
    assert "* **Fig. 9" not in t and "SH" not in t and "* **Fig. 10" in t
    # Table I without its space-limited run: only the no-limit part, no learned baselines
    del res["table1"]
    t = _text(res)
    assert "* **Learned" not in t and "escapable*" not in t
    assert "captures every configuration against every evader (Random 10/10" in t
    assert discussion({"fig13": []}) == ""
    assert discussion({}) == ""


def test_a_learned_method_without_checkpoints_is_left_out():
    res = fake_run()
    res["table1"] = [r for r in res["table1"] if r["method"] != "maddpg"]
    assert "* **Learned" not in _text(res)


def test_unknown_experiment_key_is_refused():
    with pytest.raises(ValueError, match=r"unknown experiment key.*fig99.*valid"):
        discussion({"fig99": []})


def test_paper_lines_come_from_the_paper_constants():
    lines = {e.key: e.paper for e in experiments()}
    assert lines["fig5_7"].startswith("t_c = 80.16 s (MCP), 55.20 s (GP), 78.00 s (PFP);")
    assert lines["table1"] == (
        "success Random / GP / MCP / PFP: ours 100 / 100 / 100 / 90 %, MADDPG 100 / 80 / 35 / 25 %"
    )
    assert lines["fig9"] == "one configuration: ours t_c = 8.50 s, SH t_c = 9.26 s"
    assert lines["fig12"].startswith("ours captures at t_c = 28.8 s;")


def test_run_paper_writes_the_discussion_of_its_own_rows(tmp_path, monkeypatch):
    res = fake_run()

    def fake_grid(grid, out, *args, **kwargs):
        out.mkdir(parents=True, exist_ok=True)
        return [dict(r) for r in res[out.name]]

    monkeypatch.setattr(paper, "run_grid", fake_grid)
    monkeypatch.setattr(paper, "make_figures", lambda *a, **k: [])
    report = paper.run_paper(tmp_path / "run", only=["fig9", "fig12"], progress=False)
    text = " ".join(report.read_text().split())
    assert "## Our numbers beside the paper's" in text
    assert "B-ECBVC 5/6 vs SH 2/6" in text and "fails in 3 of 10 runs" in text
    assert "* **Table I" not in text and "* **Fig. 5" not in text
    assert not list((tmp_path / "run").glob(".*.tmp"))  # written whole


def test_shielded_learned_rows_are_named_and_their_zero_contacts_said():
    res = fake_run()
    shielded = [
        {**r, "method": "maddpg-shield", "collisions": "0", "success": r["success"]}
        for r in res["table1"]
        if r["method"] == "maddpg"
    ]
    res["table1"] = res["table1"] + shielded
    learned = _bullet(_text(res), "Learned baselines")
    assert "our MADDPG with the shield succeeds in" in learned
    assert "MADDPG-SHIELD 0" in learned and "inside the shield" in learned
    res["table1"][-1] = {**res["table1"][-1], "collisions": "2"}  # a shielded contact: no claim
    assert "inside the shield" not in _bullet(_text(res), "Learned baselines")
    table1 = next(e for e in paper.experiments() if e.key == "table1")
    assert {"maddpg-shield", "sb3-shield", "mappo", "mappo-shield"} <= set(table1.grid.methods)


def test_the_interception_option_is_reported_beside_the_default_when_run():
    res = fake_run()
    assert "With interception" not in _text(res)  # not run: not mentioned
    res["fig9"] = res["fig9"] + [
        _row(
            "becbvc-intercept",
            "pfp",
            k,
            init=_mixed(k, 12),
            tc=5.0 + k,
            outcome="escaped" if k in (2, 10) else "captured",
            escapable=int(k == 10),  # a lost escapable configuration: not among the winnable
        )
        for k in range(12)
    ]
    fig9 = _bullet(_text(res), "Fig. 9")
    assert "With interception (`becbvc-intercept`): encircled 5/6, winnable 5/6" in fig9
    assert "non-encircled 5/6, winnable 5/5" in fig9
    assert "the default 6/6, winnable 6/6" in fig9
    assert "median t_c 13.0 s" in fig9  # non-encircled captures 6..9, 11: 11, 12, 13, 14, 16
