"""Self-play (training.selfplay, ``pursuit-train --algo mappo --self-play ROUNDS``): the
rounds alternate the sides, each training against the other's latest checkpoint; the curve,
the final pair, the best response and the exploitability are written."""

from __future__ import annotations

import csv
import json

import pytest

pytest.importorskip("torch")

from agents.identify import identify
from training import mappo, selfplay
from training.cli import main


def _args(tmp_path, **kw):
    base = {"steps": 128, "num_envs": 8, "n_steps": 16, "eval_every": 0, "eval_episodes": 2,
            "max_time": 12.0, "seed": 5, "self_play": 2, "out": str(tmp_path / "sp")}  # fmt: skip
    base.update(kw)
    return mappo.MAPPOArgs(**base)


def test_self_play_alternates_the_sides_against_each_others_latest(tmp_path):
    out = tmp_path / "sp"
    final = selfplay.run(_args(tmp_path, train_init="escapable"), progress=False)
    assert final == out / "final" / "pursuers"
    cfg = {
        (r, side): json.loads((out / f"round-{r}" / side / "config.json").read_text())
        for r in (1, 2)
        for side in ("pursuers", "evader")
    }
    assert cfg[1, "pursuers"]["evader_checkpoint"] == ""  # round 1: the scripted evader
    assert {cfg[r, "pursuers"]["train_init"] for r in (1, 2)} == {"any"}
    assert {cfg[r, "evader"]["train_init"] for r in (1, 2)} == {"escapable"}
    assert cfg[2, "pursuers"]["evader_checkpoint"] == str(out / "round-1" / "evader")
    # each side continues from its own latest networks; round 1's evader starts fresh
    assert cfg[2, "pursuers"]["init_from"] == str(out / "round-1" / "pursuers")
    assert cfg[2, "evader"]["init_from"] == str(out / "round-1" / "evader")
    assert cfg[1, "pursuers"]["init_from"] == cfg[1, "evader"]["init_from"] == ""
    for r in (1, 2):
        ev = cfg[r, "evader"]
        assert (ev["role"], ev["opponent"]) == ("evader", "mappo")
        assert ev["opponent_checkpoint"] == str(out / f"round-{r}" / "pursuers")
    assert identify(out / "final" / "pursuers").role == "pursuer"
    assert identify(out / "final" / "evader").role == "evader"
    br = json.loads((out / "best-response" / "config.json").read_text())
    assert br["opponent_checkpoint"] == str(out / "final" / "pursuers")
    assert br["init_from"] == ""  # the best response starts from scratch
    rows = list(csv.DictReader((out / "selfplay.csv").open()))
    assert [int(r["round"]) for r in rows] == [1, 2]
    for r in rows:
        assert 0.0 <= float(r["pursuers_success"]) <= 1.0
        assert 0.0 <= float(r["evader_escape"]) <= 1.0
    summary = json.loads((out / "selfplay.json").read_text())
    ex = summary["exploitability"]
    assert set(ex["scripted_escape"]) == set(selfplay.SCRIPTED)
    assert 0.0 <= ex["best_response_escape"] <= 1.0
    assert 0.0 <= ex["best_response_success"] <= 1.0 - ex["best_response_escape"]
    assert [r["round"] for r in summary["rounds"]] == [1, 2]
    assert all(r["pursuers_seconds"] > 0 and r["evader_seconds"] > 0 for r in summary["rounds"])
    assert (out / "selfplay.png").stat().st_size > 1000
    assert "--self-play 2" in (out / "COMMAND").read_text()


def test_the_shield_in_the_loop_makes_the_evader_meet_the_shielded_pursuers(tmp_path):
    out = tmp_path / "sp"
    selfplay.run(_args(tmp_path, self_play=1, shield_in_loop=True), progress=False)
    ev = json.loads((out / "round-1" / "evader" / "config.json").read_text())
    assert (ev["opponent"], ev["shield_in_loop"]) == ("mappo-shield", False)
    assert json.loads((out / "round-1" / "pursuers" / "config.json").read_text())["shield_in_loop"]


def test_pursuit_train_runs_self_play_and_refuses_what_does_not_fit(tmp_path, capsys):
    argv = ["--algo", "mappo", "--self-play", "1", "--steps", "128", "--num-envs", "8",
            "--n-steps", "16", "--eval-every", "0", "--eval-episodes", "1", "--max-time", "12",
            "--out", str(tmp_path / "cli"), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    assert "best-response escape rate" in capsys.readouterr().out
    assert (tmp_path / "cli" / "selfplay.json").is_file()
    with pytest.raises(ValueError, match="self-play alternates both sides"):
        selfplay.run(_args(tmp_path, role="evader", out=str(tmp_path / "x")), progress=False)
    with pytest.raises(ValueError, match=r"self-play is training\.selfplay\.run"):
        mappo.train(_args(tmp_path, out=str(tmp_path / "y")), progress=False)
    with pytest.raises(SystemExit):
        main([*argv[:2], "--self-play", "-1", "--out", str(tmp_path / "z")])
    assert "self_play must be a number of rounds" in capsys.readouterr().err
    assert not (tmp_path / "z").exists()


def test_a_pursuer_checkpoint_is_refused_as_the_evader(tmp_path):
    pur = mappo.train(_args(tmp_path, self_play=0, out=str(tmp_path / "p")), progress=False)
    with pytest.raises(ValueError, match="is a pursuer's checkpoint"):
        mappo.train(_args(tmp_path, self_play=0, evader_checkpoint=str(pur),
                          out=str(tmp_path / "q")), progress=False)  # fmt: skip
    with pytest.raises(ValueError, match=r"opponent_checkpoint=.*needs role=.evader."):
        mappo.check_args(_args(tmp_path, self_play=0, opponent_checkpoint=str(pur)))
