"""``pursuit-eval --adversary`` (eval.adversary): the grids, the tally of outcomes by
method and evader (escapes from starts that were and were not escapable), its files."""

from __future__ import annotations

import csv
import shlex

import pytest

from eval import adversary
from eval.cli import main
from eval.demo import main as demo_main


def _row(method, evader, outcome, escapable, collisions=0, success=None):
    ok = outcome == "captured" and collisions == 0
    return {
        "method": method, "evader": evader, "outcome": outcome, "escapable": str(escapable),
        "collisions": str(collisions), "success": str(int(ok if success is None else success)),
    }  # fmt: skip


def test_the_tally_counts_escapes_by_start_and_contacts_by_trial():
    rows = [
        _row("sh", "gp", "captured", 0),
        _row("sh", "gp", "captured", 0, collisions=3),
        _row("sh", "gp", "escaped", 1),
        _row("sh", "gp", "escaped", 0),
        _row("sh", "gp", "timeout", 0),
        _row("becbvc", "gp", "captured", 1),
    ]
    t = {(c["method"], c["evader"]): c for c in adversary.tally(rows, "table1")}
    sh = t["sh", "gp"]
    assert (sh["trials"], sh["success"], sh["contact_trials"], sh["escaped"]) == (5, 1, 1, 2)
    assert (sh["escapable"], sh["escaped_not_escapable"], sh["captured_not_escapable"]) == (
        1, 1, 2,
    )  # fmt: skip
    b = t["becbvc", "gp"]
    assert (b["trials"], b["escapable"], b["captured_not_escapable"]) == (1, 1, 0)
    md = adversary.markdown(list(t.values()))
    assert "| table1 | sh | gp | 5 | 1 | 1 | 2 | 1 | 1 | 2 / 4 |" in md
    assert "| table1 | becbvc | gp | 1 | 1 | 0 | 0 | 1 | 0 | – |" in md


def test_the_grids_are_table1_and_fig8a_with_every_evader():
    g = adversary.grids(["sh"], ["gp", "pfp"])
    assert set(g) == {"table1", "fig8a"}
    assert (g["table1"].scenarios, g["table1"].pursuers, g["table1"].trials) == (
        ["two_obstacles"], [3], adversary.TABLE1_TRIALS,
    )  # fmt: skip
    assert (g["fig8a"].scenarios, g["fig8a"].pursuers, g["fig8a"].init) == (["open"], [4], "mixed")
    assert g["fig8a"].trials == adversary.FIG8A_TRIALS
    for grid in g.values():
        grid.validate()


def test_pursuit_eval_adversary_writes_the_tally(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(adversary, "TABLE1_TRIALS", 2)
    monkeypatch.setattr(adversary, "FIG8A_TRIALS", 2)
    out = tmp_path / "adv"
    code = main(["--adversary", "--methods", "direct,sh", "--evaders", "gp", "--out", str(out),
                 "--workers", "1", "--quiet", "--no-record", "--no-figures"])  # fmt: skip
    assert code == 0
    with (out / "adversary.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [(r["grid"], r["method"], r["evader"], r["trials"]) for r in rows] == [
        ("table1", "direct", "gp", "2"), ("table1", "sh", "gp", "2"),
        ("fig8a", "direct", "gp", "2"), ("fig8a", "sh", "gp", "2"),
    ]  # fmt: skip
    with (out / "table1" / "trials.csv").open() as f:
        trials = list(csv.DictReader(f))
    again = adversary.tally(trials, "table1")
    assert [str(c["escaped"]) for c in again] == [r["escaped"] for r in rows[:2]]
    assert "| table1 | direct | gp | 2 |" in capsys.readouterr().out
    # the replay command of a listed escape runs (here: a trial taken as one)
    fake = {**trials[0], "outcome": "escaped", "escapable": "0"}
    (win,) = adversary.open_escapes([fake], "table1", out / "table1")
    argv = shlex.split(win["command"])
    assert argv[0] == "pursuit-demo"
    gif = tmp_path / "replay.gif"
    argv[argv.index("--save") + 1] = str(gif)
    assert demo_main([*argv[1:], "--max-time", "1"]) == 0
    assert gif.stat().st_size > 1000


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--adversary", "--paper"], "give one"),
        (["--adversary", "--evaders", "runner"], "unknown evader(s) ['runner']"),
    ],
)
def test_bad_adversary_runs_are_refused(tmp_path, capsys, argv, needle):
    with pytest.raises(SystemExit) as e:
        main([*argv, "--out", str(tmp_path / "x")])
    assert e.value.code == 2
    assert needle in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_escapes_from_starts_that_were_not_escapable_are_listed_with_a_replay():
    rows = [
        {**_row("sh", "gp", "escaped", 0), "seed": "7", "init": "any"},
        {**_row("sh", "gp", "escaped", 1), "seed": "8", "init": "any"},
        {**_row("sh", "pfp", "captured", 0), "seed": "9", "init": "any"},
        {**_row("becbvc", "gp", "escaped", 0), "seed": "3", "init": "encircled"},
    ]
    wins = adversary.open_escapes(rows, "fig8a", "res/fig8a")
    assert [(w["method"], w["evader"], w["seed"]) for w in wins] == [
        ("becbvc", "gp", 3),
        ("sh", "gp", 7),
    ]
    cmd = wins[0]["command"]
    assert cmd.startswith("pursuit-demo --grid res/fig8a/grid.json --scenario open --pursuers 4 "
                          "--method becbvc --evader gp")  # fmt: skip
    assert "--seed 3 --init encircled --save fig8a-becbvc-gp-3.gif" in cmd


def test_learned_evaders_run_only_in_the_grids_of_their_team_size():
    """The shipped learned evaders were trained against 3 pursuers: Table I's grid runs them,
    Fig. 8a's (4 pursuers) does not, and a grid that asks for that is refused up front."""
    from agents.shipped import learned_evaders
    from eval.grid import Grid

    learned = learned_evaders()
    if not learned:
        pytest.skip("no learned evader here")
    g = adversary.grids(["sh"])
    assert set(learned) <= set(g["table1"].evaders)
    assert not set(learned) & set(g["fig8a"].evaders)
    assert set(g["fig8a"].evaders) == {"random", "gp", "mcp", "pfp"}
    with pytest.raises(
        ValueError, match=rf"learned evader {learned[0]} was trained against n_pursuers=3"
    ):
        Grid(["sh"], [learned[0]], ["open"], [4], trials=1).validate()
