"""Learned evaders (``learned-<pursuer method>``, agents.shipped): found where the pursuers'
checkpoints are, identified as evaders from the file, run by name in the env and in
``pursuit-eval``, exported to shipped actor files with the same actions, and refused with a
``CheckpointError`` naming the file when damaged or a pursuer's."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

import pursuit_env
from agents import make_learned_evader, make_policy, shipped
from agents.checkpoints import CheckpointError, read_actor_file, torch_bytes
from agents.identify import identify
from agents.mappo_policy import MAPPOPursuer
from agents.shipped import export as exporter
from eval.grid import Grid, available, checkpoints_used, make_policies, run_trial
from pursuit_env.registry import make_registered_policy
from training import mappo

NAME = "learned-direct"
"""The evader the fixture trains: against pursuers that head straight at it."""

ENV = {"scenario": "two_obstacles", "n_pursuers": 3}


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    """A checkpoint root holding ``evaders/learned-direct`` (a few hundred MAPPO steps)."""
    base = tmp_path_factory.mktemp("ck")
    out = base / "evaders" / NAME
    args = mappo.MAPPOArgs(
        steps=256, num_envs=8, n_steps=16, eval_every=0, max_time=12.0, seed=1,
        out=str(out), role="evader", opponent="direct", reward_exit=1.0,
    )  # fmt: skip
    mappo.train(args, progress=False)
    return base


@pytest.fixture
def here(root, monkeypatch):
    """Checkpoints come from the fixture's root (``PURSUIT_CHECKPOINTS``)."""
    monkeypatch.setenv(shipped.ENV_VAR, str(root))
    return root


def _evader_actions(policy, seeds=(0, 1), steps=5):
    """The policy's commands on the evader's views of a few steps, against direct pursuers."""
    env = pursuit_env.parallel_env(**ENV, pursuer_policy="direct", evader_policy=None)
    out = []
    for seed in seeds:
        env.reset(seed=seed)
        policy.reset(seed=seed)
        for _ in range(steps):
            a = policy.act(env.view("evader_0"))
            out.append(a)
            env.step({"evader_0": a})
    return np.array(out)


def test_the_checkpoint_says_it_is_an_evader_and_whom_it_was_trained_against(here):
    assert shipped.learned_evaders() == [NAME]
    info = identify(here / "evaders" / NAME)
    assert (info.role, info.method) == ("evader", "mappo")
    assert (info.config["role"], info.config["opponent"]) == ("evader", "direct")


def test_a_learned_evader_runs_by_name_in_the_env_and_the_registry(here):
    pol = make_registered_policy(NAME)
    assert isinstance(pol, MAPPOPursuer)
    direct = make_policy("mappo", checkpoint=str(here / "evaders" / NAME))
    assert np.array_equal(_evader_actions(pol), _evader_actions(direct))
    manual = pursuit_env.parallel_env(**ENV, evader_policy=None)  # every robot an agent
    manual.reset(seed=4)
    scripted = pursuit_env.parallel_env(**ENV, evader_policy=NAME)
    scripted.reset(seed=4)
    assert scripted.agents == ["pursuer_0", "pursuer_1", "pursuer_2"]
    assert np.array_equal(manual.state(), scripted.state())
    for _ in range(5):  # the env's evader is the learned one: the same steps as by hand
        still = {p: np.zeros(2) for p in scripted.agents}
        manual.step({**still, "evader_0": direct.act(manual.view("evader_0"))})
        scripted.step(still)
        assert np.array_equal(manual.state(), scripted.state())


def test_an_unknown_learned_evader_names_where_it_looked(here):
    with pytest.raises(ValueError, match=r"no learned evader 'learned-nobody'.*learned-direct"):
        make_registered_policy("learned-nobody")


def test_a_pursuers_checkpoint_is_not_taken_for_an_evader(here, tmp_path):
    folder = tmp_path / "p"
    mappo.train(
        mappo.MAPPOArgs(steps=128, num_envs=8, n_steps=16, eval_every=0, max_time=12.0,
                        out=str(folder)),
        progress=False,
    )  # fmt: skip
    with pytest.raises(CheckpointError, match=r"pursuer's, not an evader's") as e:
        make_learned_evader(NAME, checkpoint=folder)
    assert str(folder / "mappo.pt") in str(e.value)


def test_the_exported_evader_records_its_side_and_acts_bit_for_bit(here, tmp_path):
    out = exporter.export(here / "evaders" / NAME, tmp_path / f"{NAME}.pt")
    ck = read_actor_file(out, "mappo")
    assert (ck["role"], ck["opponent"], ck["method"]) == ("evader", "direct", "mappo")
    assert "evader" not in ck
    assert identify(out).role == "evader"
    a = _evader_actions(make_learned_evader(NAME, checkpoint=out))
    b = _evader_actions(make_learned_evader(NAME))
    assert np.array_equal(a, b)
    dest = tmp_path / "shipped"
    written = exporter.export_all(here, dest)
    assert dest / "evaders" / f"{NAME}.pt" in written


@pytest.mark.parametrize("damage", ["truncate", "role", "shape"])
def test_damaged_evader_files_are_refused_naming_the_file(here, tmp_path, damage):
    good = exporter.export(here / "evaders" / NAME, tmp_path / "good.pt")
    bad = tmp_path / "bad.pt"
    if damage == "truncate":
        bad.write_bytes(good.read_bytes()[:-200])
    else:
        ck = read_actor_file(good, "mappo")
        if damage == "role":
            ck["role"] = "referee"
        else:
            w = next(k for k in ck["actors"][0] if k.endswith("weight"))
            ck["actors"][0][w] = ck["actors"][0][w][:, :-1].clone()
        bad.write_bytes(torch_bytes(ck))
    with pytest.raises(CheckpointError) as e:
        make_learned_evader(NAME, checkpoint=bad)
    assert str(bad) in str(e.value), str(e.value)


def test_pursuit_eval_runs_a_learned_evader_and_records_its_file(here):
    grid = Grid(methods=["direct"], evaders=[NAME, "gp"], scenarios=["two_obstacles"],
                pursuers=[3], trials=1, env={"max_time": 12.0})  # fmt: skip
    grid.validate()
    assert available("direct", NAME) and not available("direct", "learned-nobody")
    used = checkpoints_used(grid)
    assert list(used["evaders"]) == [NAME]
    assert used["evaders"][NAME]["path"].endswith(f"{NAME}/mappo.pt")
    spec = next(s for s in grid.specs() if s["evader"] == NAME)
    env = pursuit_env.parallel_env(scenario="two_obstacles", n_pursuers=3, max_time=12.0)
    assert isinstance(make_policies(spec, env)["evader_0"], MAPPOPursuer)
    row = run_trial(spec)
    assert row["evader"] == NAME and row["steps"] > 0
    with pytest.raises(ValueError, match=r"unknown evader\(s\) \['runner'\].*learned-direct"):
        Grid(methods=["direct"], evaders=["runner"]).validate()


def test_a_learned_pursuer_meets_a_learned_evader_with_its_default_checkpoint(
    here, tmp_path, monkeypatch
):
    """Against ``learned-<m>`` a learned method runs the checkpoint ``make_policy`` loads."""
    from eval.grid import checkpoint_for

    assert checkpoint_for("mappo", NAME) is None  # the fixture's root has no pursuers
    src = shipped.REPO_CHECKPOINTS / "mappo" / "table1-gp"
    if not src.is_dir():
        pytest.skip(f"no {src} in this checkout")
    shutil.copytree(here / "evaders", tmp_path / "evaders")
    shutil.copytree(src, tmp_path / "mappo" / "table1-gp")
    monkeypatch.setenv(shipped.ENV_VAR, str(tmp_path))
    assert checkpoint_for("mappo", NAME) == checkpoint_for("mappo", "gp")
    assert checkpoint_for("mappo-shield", NAME) == checkpoint_for("mappo", "gp")


def test_the_demo_watches_an_evader_checkpoint_against_its_opponent(here, tmp_path, capsys):
    from eval.demo import main

    gif = tmp_path / "x.gif"
    code = main(["--checkpoint", str(here / "evaders" / NAME), "--save", str(gif),
                 "--max-time", "1"])  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0
    assert gif.stat().st_size > 1000
    assert "pursuers=direct evader=mappo" in out, out  # the opponent its config records


def test_the_package_data_pattern_covers_the_shipped_evaders():
    import tomllib

    root = Path(__file__).resolve().parents[2]
    data = tomllib.loads((root / "pyproject.toml").read_text())
    globs = data["tool"]["setuptools"]["package-data"]["agents.shipped"]
    p = Path("evaders") / f"{NAME}.pt"
    assert any(p.match(g) for g in globs), globs


# --- the shipped learned evaders -----------------------------------------------------
ROOT = Path(__file__).resolve().parents[2]
SHIPPED_EVADERS = sorted(p.stem for p in (ROOT / "agents" / "shipped" / "evaders").glob("*.pt"))
"""The learned evaders shipped as package data (and their training folders in checkpoints/)."""


def test_the_shipped_evaders_are_the_committed_training_runs():
    assert SHIPPED_EVADERS, "no learned evader is shipped"
    folders = sorted(p.name for p in (ROOT / "checkpoints" / "evaders").iterdir() if p.is_dir())
    assert folders == SHIPPED_EVADERS
    for name in SHIPPED_EVADERS:
        cfg = identify(ROOT / "checkpoints" / "evaders" / name).config
        assert name == f"learned-{cfg['opponent']}"  # the naming convention
        assert cfg["out"] == f"checkpoints/evaders/{name}"
        command = (ROOT / "checkpoints" / "evaders" / name / "COMMAND").read_text()
        assert f"--out checkpoints/evaders/{name}" in command and "--role evader" in command


@pytest.mark.parametrize("name", SHIPPED_EVADERS)
def test_a_shipped_evader_loads_and_acts_as_its_training_folder(name, monkeypatch, tmp_path):
    folder = ROOT / "checkpoints" / "evaders" / name
    ck = read_actor_file(ROOT / "agents" / "shipped" / "evaders" / f"{name}.pt", "mappo")
    assert (ck["role"], f"learned-{ck['opponent']}") == ("evader", name)
    again = exporter.export(folder, tmp_path / f"{name}.pt")  # the committed file is current
    mine = read_actor_file(again, "mappo")
    for k in ("format", "method", "role", "opponent", "config", "source"):
        assert mine[k] == ck[k], k
    assert all(torch.equal(mine["actors"][0][k], ck["actors"][0][k]) for k in ck["actors"][0])
    from_folder = _evader_actions(make_learned_evader(name, checkpoint=folder))
    monkeypatch.delenv(shipped.ENV_VAR, raising=False)
    monkeypatch.setattr(shipped, "REPO_CHECKPOINTS", ROOT / "no-checkpoints-here")
    assert shipped.learned_evaders() == SHIPPED_EVADERS  # an installed package finds them
    assert np.array_equal(_evader_actions(make_registered_policy(name)), from_folder)


@pytest.mark.parametrize("name", SHIPPED_EVADERS)
def test_a_damaged_copy_of_a_shipped_evader_is_refused(name, tmp_path):
    src = ROOT / "agents" / "shipped" / "evaders" / f"{name}.pt"
    cut = tmp_path / "cut.pt"
    cut.write_bytes(src.read_bytes()[: src.stat().st_size // 2])
    flipped = tmp_path / "flipped.pt"
    ck = read_actor_file(src, "mappo")
    ck["actors"][0] = {k: v.clone() for k, v in ck["actors"][0].items()}
    w = next(k for k in ck["actors"][0] if k.endswith("bias"))
    ck["actors"][0][w][0] = float("nan")
    flipped.write_bytes(torch_bytes(ck))
    for bad in (cut, flipped):
        with pytest.raises(CheckpointError) as e:
            make_learned_evader(name, checkpoint=bad)
        assert str(bad) in str(e.value), str(e.value)


def test_the_training_curves_plot_every_shipped_evader(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "curves.png"
    r = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "adversary_curves.py"), "--out", str(out)],
        capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-1500:]
    assert out.stat().st_size > 10_000
