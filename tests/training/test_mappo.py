"""MAPPO (training/mappo.py): targets, determinism, checkpoints, resume, registry."""

import ast
import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

import agents
import pursuit_env
from agents import make_policy
from agents.checkpoints import CheckpointError, torch_bytes
from agents.mappo_policy import MAPPOPursuer, read_mappo
from agents.networks import forward_rows
from eval import rollout
from eval.grid import CHECKPOINT_FILES, checkpoint_for
from pursuit_env.outcome import Outcome
from training import maddpg, mappo
from training.common import learner_won

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def registered(monkeypatch):
    """``mappo`` as pyproject.toml declares it (the installed metadata may predate it)."""
    eps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["entry-points"]
    monkeypatch.setitem(agents.POLICIES, "mappo", eps["pursuit_env.policies"]["mappo"])


def _args(tmp_path, **kw):
    base = {
        "steps": 128,
        "num_envs": 8,
        "n_steps": 16,
        "eval_every": 0,
        "max_time": 12.0,
        "out": str(tmp_path / "run"),
        "seed": 3,
    }
    base.update(kw)
    return mappo.MAPPOArgs(**base)


# ------------------------------------------------------------------ targets
def test_gae_by_hand_terminations_mask_truncations_bootstrap():
    g, lam = 0.9, 0.8
    rew = torch.tensor([[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]])
    val = torch.tensor([[0.5, 0.5], [1.0, 1.0], [1.5, 1.5]])
    # column 0: one episode; column 1: terminated at t=0, truncated at t=1 with V(final)=10
    nxt = torch.tensor([[1.0, 7.0], [1.5, 10.0], [4.0, 4.0]])
    term = torch.tensor([[0.0, 1.0], [0.0, 0.0], [0.0, 0.0]])
    ended = torch.tensor([[0.0, 1.0], [0.0, 1.0], [0.0, 0.0]])
    adv, ret = mappo.gae(rew, val, nxt, term, ended, g, lam)
    # column 0: delta = 1.4, 2.35, 5.1; A2 = 5.1, A1 = 2.35 + 0.72 * 5.1, A0 = 1.4 + 0.72 A1
    a1 = 2.35 + 0.72 * 5.1
    # column 1: t=0 terminated: delta = 1 - 0.5 (the 7 is masked), the recursion cut;
    # t=1 truncated: delta = 2 + 0.9 * 10 - 1 = 10 (bootstrapped), cut from t=2
    expected = torch.tensor([[1.4 + 0.72 * a1, 0.5], [a1, 10.0], [5.1, 5.1]])
    assert torch.allclose(adv, expected, atol=1e-5)
    assert torch.allclose(ret, expected + val, atol=1e-5)


def test_bootstrap_values_take_the_final_value_where_an_episode_ended():
    values = np.array([[1.0], [2.0], [3.0]])
    final = np.array([[0.0], [20.0], [0.0]])
    ended = np.array([[0.0], [1.0], [0.0]])
    nxt = mappo.bootstrap_values(values, np.array([4.0]), final, ended)
    assert nxt.tolist() == [[2.0], [20.0], [4.0]]  # not 3 (the next episode's first value)


def test_vector_env_final_state_is_the_ended_worlds_state():
    kw = {"scenario": "two_obstacles", "evader_policy": "random", "max_cycles": 4}
    venv = pursuit_env.vector_env(num_envs=4, **kw)
    venv.reset(seed=3)
    u = {a: np.full((4, 2), 0.5) for a in venv.possible_agents}
    for _ in range(3):
        *_, infos = venv.step(u)
        assert infos["final_state"].shape == (4, venv.state_space.shape[0])
        assert infos["final_state"].dtype == np.float32 and not infos["final_state"].any()
    *_, trunc, infos = venv.step(u)
    assert trunc["pursuer_0"].all()
    for k in range(4):
        single = pursuit_env.parallel_env(**kw)
        single.reset(seed=3 + k)
        for _ in range(4):
            single.step(dict.fromkeys(single.agents, np.full(2, 0.5)))
        assert np.array_equal(infos["final_state"][k], single.state())
    assert not np.array_equal(venv.state(), infos["final_state"])  # the new episodes'


def test_truncated_rows_bootstrap_from_final_observation_and_state(tmp_path, monkeypatch):
    steps, calls = [], []
    real_make, real_value = mappo.make_vec_env, mappo.MAPPO.value

    def make(a):
        venv = real_make(a)
        real_step = venv.step

        def step(actions):
            out = real_step(actions)
            steps.append((out[2]["pursuer_0"].copy(), out[3]["pursuer_0"].copy(), out[4]))
            return out

        venv.step = step
        return venv

    def value(self, obs, state):
        calls.append((len(steps), obs.copy(), state.copy()))
        return real_value(self, obs, state)

    monkeypatch.setattr(mappo, "make_vec_env", make)
    monkeypatch.setattr(mappo.MAPPO, "value", value)
    mappo.train(_args(tmp_path, max_time=1.2, num_envs=4, steps=64), progress=False)
    checked = 0
    for after, obs, state in calls:
        if after % 16 == 0 and len(obs) == 12:  # the rollout-end bootstrap
            continue
        term, trunc, infos = steps[after - 1]
        cut = np.flatnonzero(trunc & ~term)
        assert len(cut) and len(obs) == 3 * len(cut)
        fo = np.stack([infos["final_observation"][f"pursuer_{i}"] for i in range(3)], axis=1)
        assert np.array_equal(obs.reshape(len(cut), 3, -1), fo[cut])
        assert np.array_equal(state.reshape(len(cut), 3, -1)[:, 1], infos["final_state"][cut])
        checked += 1
    assert checked >= 3  # 1.2 s = 5 steps: every world truncates several times


def test_value_norm_debiased_statistics_round_trip():
    vn = mappo.ValueNorm()
    x = torch.tensor([1.0, 3.0, 5.0, 7.0])
    vn.update(x)
    mean, std = vn.stats()
    assert float(mean) == pytest.approx(4.0)  # debiased: the first batch's own mean
    assert float(std) == pytest.approx(float(x.std(unbiased=False)), rel=1e-6)
    assert torch.allclose(vn.denormalize(vn.normalize(x)), x, atol=1e-6)
    assert torch.equal(mappo.ValueNorm(enabled=False).normalize(x), x)


# ------------------------------------------------------------------ training
def test_same_seed_same_first_update(tmp_path):
    ca = read_mappo(mappo.train(_args(tmp_path / "a"), progress=False))
    cb = read_mappo(mappo.train(_args(tmp_path / "b"), progress=False))
    assert ca["updates"] == 1 == cb["updates"]
    for k in ca["actor"]:
        assert torch.equal(ca["actor"][k], cb["actor"][k]), k
    for k in ca["networks"]["critic"]:
        assert torch.equal(ca["networks"]["critic"][k], cb["networks"]["critic"][k]), k
    assert torch.equal(ca["networks"]["log_std"], cb["networks"]["log_std"])
    cc = read_mappo(mappo.train(_args(tmp_path / "c", seed=4), progress=False))
    assert not torch.equal(ca["actor"]["1.weight"], cc["actor"]["1.weight"])
    torch.manual_seed(3)  # the run's initial parameters: the update changed them
    fresh = mappo.MAPPO(30, 25, _args(tmp_path), np.ones(30), np.ones(25))
    assert not torch.equal(ca["actor"]["1.weight"], fresh.actor.state_dict()["1.weight"])


def test_smoke_run_gives_a_checkpoint_make_policy_runs(tmp_path, registered):
    out = mappo.train(_args(tmp_path, steps=384, eval_every=128, eval_episodes=1), progress=False)
    rows = (out / "curve.csv").read_text().strip().splitlines()
    assert rows[0] == "step,success_rate,capture_time,wall_time" and len(rows) == 4
    assert [int(r.split(",")[0]) for r in rows[1:]] == [128, 256, 384]
    assert (out / "curve.png").stat().st_size > 1000
    assert (out / "config.json").is_file() and (out / "logs" / "progress.csv").is_file()
    pol = make_policy("mappo", checkpoint=out)
    assert isinstance(pol, MAPPOPursuer)
    env = pursuit_env.parallel_env(scenario="two_obstacles", n_pursuers=3, max_time=10.0)
    pols = {
        a: make_policy("random") if a == "evader_0" else make_policy("mappo", checkpoint=out)
        for a in env.possible_agents
    }
    ep = rollout(env, pols, seed=0)
    assert ep.steps > 0
    env.reset(seed=1)  # the action is the deterministic mean of the trained actor
    view = env.view("pursuer_1")
    ck = read_mappo(out)
    net = mappo.make_actor(*ck["actor_args"])
    net.load_state_dict(ck["actor"])
    with torch.no_grad():  # the row-independent forward (act_many's numbers), ~ net(x)
        x = torch.as_tensor(pursuit_env.encode(view))[None]
        mean = forward_rows(net, x)[0].numpy()
        assert np.allclose(mean, net(x)[0].numpy(), atol=1e-6)
    assert np.array_equal(pol.act(view), mean) and np.array_equal(pol.act(view), mean)


def test_resume_continues_the_run(tmp_path):
    a = _args(tmp_path, steps=128, eval_every=128, eval_episodes=1)
    out = mappo.train(a, progress=False)
    first = read_mappo(out)
    a.steps = 256
    mappo.train(a, resume=True, progress=False)
    ck = read_mappo(out)
    assert ck["step"] == 256 and ck["updates"] == 2 and ck["wall_time"] >= first["wall_time"]
    assert not torch.equal(ck["actor"]["1.weight"], first["actor"]["1.weight"])
    opt = ck["networks"]["opt_critic"]["state"]
    assert int(next(iter(opt.values()))["step"]) == 2 * 5 * 2  # Adam kept counting
    rows = (out / "curve.csv").read_text().strip().splitlines()
    assert [r.split(",")[0] for r in rows[1:]] == ["128", "256"]
    with pytest.raises(ValueError, match=r"mappo\.pt has hidden=64, this run 32"):
        mappo.train(_args(tmp_path, steps=384, hidden=32), resume=True, progress=False)


def test_init_from_starts_a_new_run_from_another_runs_networks(tmp_path):
    """--init-from: the networks and optimiser state of that run, a fresh count of updates."""
    a = mappo.train(_args(tmp_path / "a"), progress=False)
    b = read_mappo(mappo.train(_args(tmp_path / "b", init_from=str(a)), progress=False))
    c = read_mappo(mappo.train(_args(tmp_path / "c"), progress=False))
    assert b["updates"] == 1 == c["updates"] and b["step"] == 128
    steps = [int(next(iter(ck["networks"]["opt_critic"]["state"].values()))["step"])
             for ck in (b, c)]  # fmt: skip
    assert steps == [2 * 5 * 2, 5 * 2]  # b's Adam continued a's
    assert not torch.equal(b["actor"]["1.weight"], c["actor"]["1.weight"])
    assert b["config"]["init_from"] == str(a)
    with pytest.raises(ValueError, match=r"mappo\.pt has hidden=64, this run 32; start from"):
        mappo.train(_args(tmp_path / "d", hidden=32, init_from=str(a)), progress=False)
    with pytest.raises(ValueError, match="obs_scale"):
        mappo.train(_args(tmp_path / "e", obstacle_length=2.0, init_from=str(a)), progress=False)
    with pytest.raises(ValueError, match="role='pursuer', this run 'evader'"):
        mappo.train(_args(tmp_path / "f", role="evader", init_from=str(a)), progress=False)
    assert not (tmp_path / "d").exists()  # refused before anything was written


def test_bad_checkpoints_are_refused_naming_the_file(tmp_path, registered, monkeypatch):
    monkeypatch.setenv("PURSUIT_CHECKPOINTS", str(tmp_path / "none"))  # no default to load
    with pytest.raises(ValueError, match="checkpoint=PATH"):
        make_policy("mappo")
    with pytest.raises(CheckpointError, match=r"nothing\.pt does not exist"):
        make_policy("mappo", checkpoint=tmp_path / "nothing.pt")
    out = mappo.train(_args(tmp_path), progress=False)
    good = (out / "mappo.pt").read_bytes()
    cut = tmp_path / "cut" / "mappo.pt"
    cut.parent.mkdir()
    cut.write_bytes(good[: len(good) // 2])
    with pytest.raises(CheckpointError, match=r"cut/mappo\.pt is not a readable torch file"):
        make_policy("mappo", checkpoint=cut.parent)
    foreign = tmp_path / "foreign"
    mad = maddpg.train(
        maddpg.Args(steps=50, learning_starts=50, eval_every=0, out=str(foreign)), progress=False
    )
    (mad / "maddpg.pt").rename(foreign / "mappo.pt")
    with pytest.raises(CheckpointError, match=r"foreign/mappo\.pt is not a pursuit-mappo-1"):
        make_policy("mappo", checkpoint=foreign)
    ck = torch.load(out / "mappo.pt", weights_only=True)
    ck["actor"]["1.weight"] = torch.zeros(64, 5)
    shape = tmp_path / "shape" / "mappo.pt"
    shape.parent.mkdir()
    shape.write_bytes(torch_bytes(ck))
    with pytest.raises(CheckpointError, match=r"shape/mappo\.pt: actor 1\.weight has shape"):
        make_policy("mappo", checkpoint=shape)
    # the resume state is checked too, and a refused resume leaves the run untouched
    ck = torch.load(out / "mappo.pt", weights_only=True)
    ck["networks"]["critic"]["net.0.weight"] = torch.zeros(3, 3)
    (out / "mappo.pt").write_bytes(torch_bytes(ck))
    before = (out / "curve.csv").read_bytes()
    with pytest.raises(CheckpointError, match=r"run/mappo\.pt: networks\.critic net\.0\.weight"):
        mappo.train(_args(tmp_path, steps=256), resume=True, progress=False)
    assert (out / "curve.csv").read_bytes() == before


# ------------------------------------------------------------------ settings, registry
def test_every_setting_is_a_flag_and_bad_ones_are_refused(tmp_path):
    import dataclasses

    names = {f.name for f in dataclasses.fields(mappo.MAPPOArgs)} - {"extra"}
    assert names - set(mappo.CLI_FIELDS) == {"hard_starts", "hard_gap"}
    for bad, match in (
        ({"hard_starts": 0.5}, "hard_starts"),
        ({"num_envs": 0}, "num_envs"),
        ({"minibatches": 10_000}, "minibatches"),
        ({"gamma": 1.5}, "gamma"),
    ):
        with pytest.raises(ValueError, match=match):
            mappo.train(_args(tmp_path / "x", **bad), progress=False)
    assert not (tmp_path / "x").exists()  # refused before anything was written
    r = subprocess.run(
        [sys.executable, "-m", "training.cli", "--algo", "mappo", "--help"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 0 and "--num-envs" in r.stdout and "--gae-lambda" in r.stdout


def test_registry_and_eval_find_mappo_checkpoints(tmp_path, monkeypatch):
    eps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["entry-points"]
    assert eps["pursuit_env.policies"]["mappo"] == "agents.mappo_policy:MAPPOPursuer"
    assert CHECKPOINT_FILES["mappo"] == "mappo.pt"
    monkeypatch.setenv("PURSUIT_CHECKPOINTS", str(tmp_path))
    assert checkpoint_for("mappo", "gp") is None
    mappo.train(_args(tmp_path, out=str(tmp_path / "mappo" / "table1-gp")), progress=False)
    assert checkpoint_for("mappo", "gp") == tmp_path / "mappo" / "table1-gp" / "mappo.pt"


def test_shipped_checkpoints_load_as_data_and_act():
    folders = sorted((ROOT / "checkpoints" / "mappo").glob("table1-*"))
    assert {f.name for f in folders} >= {"table1-gp"}
    env = pursuit_env.parallel_env(scenario="two_obstacles", n_pursuers=3)
    env.reset(seed=0)
    for folder in folders:
        pol = MAPPOPursuer(folder)
        acts = np.stack([pol.act(env.view(f"pursuer_{i}")) for i in range(3)])
        assert np.isfinite(acts).all() and (np.abs(acts) <= 1).all()
        last = (folder / "curve.csv").read_text().strip().splitlines()[-1].split(",")
        assert int(last[0]) == read_mappo(folder)["step"]
        assert (folder / "COMMAND").read_text().startswith("pursuit-train --algo mappo")


# ------------------------------------------------------------------ the shield in the loop
FAST = {"pursuer_speed": 3.0}
"""Pursuers ten times as fast as Table I's, so that a short run meets the cells' walls."""


class _Given:
    """A Policy that returns the action it was handed (to shield it as ShieldedPolicy)."""

    def __init__(self) -> None:
        self.action = np.zeros(2, np.float32)

    def reset(self, seed=None) -> None:
        pass

    def act(self, view):
        return self.action


def test_vector_env_view_is_the_single_envs_view():
    kw = {"scenario": "two_obstacles", "n_pursuers": 3, "evader_policy": "gp", "max_time": 1.0}
    venv = pursuit_env.vector_env(num_envs=4, **kw)
    env = pursuit_env.parallel_env(**kw).unwrapped
    with pytest.raises(RuntimeError, match="reset"):
        venv.view(0, "pursuer_0")
    venv.reset(seed=5)
    env.reset(seed=7)  # world 2
    rng = np.random.default_rng(0)
    for _ in range(12):  # past the 1 s time limit: world 2's second episode is not env's
        u = rng.uniform(-1, 1, (3, 4, 2)).astype(np.float32)
        for name in ("pursuer_1", "evader_0"):
            if env.agents:
                a, b = venv.view(2, name), env.view(name)
                assert a.index == b.index and a.time == b.time
                assert np.array_equal(a.positions, b.positions)
                assert np.array_equal(a.velocities, b.velocities)
        venv.step({f"pursuer_{i}": u[i] for i in range(3)})
        if env.agents:
            env.step({f"pursuer_{i}": u[i, 2] for i in range(3)})
    assert venv.view(2, "pursuer_0").time < 1.0  # the autoreset's new episode
    for bad, match in ((4, "k must be in"), (True, "k must be an integer")):
        with pytest.raises(ValueError, match=match):
            venv.view(bad, "pursuer_0")
    with pytest.raises(ValueError, match="unknown robot"):
        venv.view(0, "pursuer_9")


def test_training_shield_is_shieldedpolicy_and_keeps_targets_in_the_cells():
    from agents.geometry import point_in_convex
    from agents.shield import ShieldedPolicy, action_target

    venv = pursuit_env.vector_env(
        num_envs=6, scenario="two_obstacles", n_pursuers=3,
        evader_policy="gp", max_time=20.0,
    )  # fmt: skip
    names = list(venv.possible_agents)
    venv.reset(seed=11)
    shield, given = mappo.TrainingShield(), _Given()
    ref = ShieldedPolicy(given)
    changed = 0
    for _ in range(60):  # every pursuer heads full speed for its nearest teammate
        want = np.zeros((6, 3, 2), np.float32)
        for k in range(6):
            pos = venv.view(k, "pursuer_0").positions[:3]
            for i in range(3):
                d = pos - pos[i]
                dist = np.hypot(d[:, 0], d[:, 1])
                dist[i] = np.inf
                j = int(np.argmin(dist))
                want[k, i] = d[j] / dist[j]
        out, corr = shield(venv, names, want)
        assert out.dtype == np.float32 and corr.shape == (6, 3)
        for k in range(6):
            for i, name in enumerate(names):
                view = venv.view(k, name)
                given.action = want[k, i]
                assert np.array_equal(out[k, i], ref.act(view))  # the shield's own code
                cell = ref.cells.safety_cell(view)
                assert point_in_convex(*action_target(view, out[k, i]), cell, 1e-9)
                assert corr[k, i] == pytest.approx(np.hypot(*(out[k, i] - want[k, i])), abs=1e-6)
                changed += not np.array_equal(out[k, i], want[k, i])
        _, _, _, _, infos = venv.step({x: out[:, i] for i, x in enumerate(names)})
        assert (infos["contacts"] == 0).all()
    assert changed > 50 and shield.changed == changed and shield.decisions == 60 * 18


def _spied_run(tmp_path, monkeypatch, **kw):
    """Train with a spy on the vector env: (the actions stepped, the views before each)."""
    seen = []
    real = mappo.make_vec_env

    def spy(args):
        venv = real(args)
        step = venv.step

        def spied(actions):
            views = [[venv.view(k, a) for a in actions] for k in range(venv.num_envs)]
            seen.append(({a: np.array(u) for a, u in actions.items()}, views))
            return step(actions)

        venv.step = spied
        return venv

    monkeypatch.setattr(mappo, "make_vec_env", spy)
    out = mappo.train(_args(tmp_path, **kw), progress=False)
    return out, seen


def test_shield_in_loop_steps_shielded_actions_and_gives_a_loadable_checkpoint(
    tmp_path, monkeypatch, registered
):
    from agents.geometry import point_in_convex
    from agents.shield import action_target

    # fast, wide exploration: the shield changes about 5 % of the first rollout's actions
    kw = {"shield_in_loop": True, "shield_penalty": 1.0, "log_std_init": 1.0, "extra": FAST}
    out, seen = _spied_run(tmp_path, monkeypatch, steps=256, eval_every=256, eval_episodes=1, **kw)
    cells = mappo.TrainingShield().cells
    for actions, views in seen:
        for k, row in enumerate(views):
            for view in row:
                u = actions[view.agent][k]
                assert point_in_convex(*action_target(view, u), cells.safety_cell(view), 1e-9)
    ck = read_mappo(out)
    assert ck["config"]["shield_in_loop"] is True and ck["config"]["shield_penalty"] == 1.0
    pol = make_policy("mappo", checkpoint=out)
    env = pursuit_env.parallel_env(scenario="two_obstacles", n_pursuers=3)
    env.reset(seed=0)
    assert np.isfinite(pol.act(env.view("pursuer_0"))).all()
    shielded = make_policy("mappo", checkpoint=out, shield=True)
    assert np.isfinite(shielded.act(env.view("pursuer_0"))).all()
    import csv

    rows = list(csv.DictReader((out / "logs" / "progress.csv").open()))
    changed = [float(r["train/shield_changed"]) for r in rows if r["train/shield_changed"]]
    assert len(changed) == 2 and min(changed) > 0.01  # the shield did change actions


def test_shield_in_loop_same_seed_same_first_update_and_it_differs_from_bare(tmp_path):
    # fast, wide exploration: the shield changes about 5 % of the first rollout's actions
    kw = {"shield_in_loop": True, "shield_penalty": 1.0, "log_std_init": 1.0, "extra": FAST}
    ca = read_mappo(mappo.train(_args(tmp_path / "a", **kw), progress=False))
    cb = read_mappo(mappo.train(_args(tmp_path / "b", **kw), progress=False))
    bare = mappo.train(_args(tmp_path / "c", log_std_init=1.0, extra=FAST), progress=False)
    bare = read_mappo(bare)
    assert ca["updates"] == 1 == cb["updates"]
    for k in ca["actor"]:
        assert torch.equal(ca["actor"][k], cb["actor"][k]), k
    for k in ca["networks"]["critic"]:
        assert torch.equal(ca["networks"]["critic"][k], cb["networks"]["critic"][k]), k
    # the shield changed some executed actions, so the rewards and the update differ
    assert not torch.equal(
        ca["networks"]["critic"]["net.0.weight"], bare["networks"]["critic"]["net.0.weight"]
    )


def test_shield_penalty_needs_the_shield_and_a_valid_value(tmp_path):
    for bad, match in (
        ({"shield_penalty": 1.0}, "needs shield_in_loop"),
        ({"shield_in_loop": True, "shield_penalty": -1.0}, "shield_penalty must be"),
        ({"shield_in_loop": True, "shield_penalty": float("nan")}, "shield_penalty must be"),
        ({"shield_in_loop": 1}, "shield_in_loop must be True or False"),
    ):
        with pytest.raises(ValueError, match=match):
            mappo.train(_args(tmp_path / "x", **bad), progress=False)
    assert not (tmp_path / "x").exists()
    r = subprocess.run(
        [sys.executable, "-m", "training.cli", "--algo", "mappo", "--help"],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert "--shield-in-loop" in r.stdout and "--shield-penalty" in r.stdout


# ------------------------------------------------------------------ the evader learns
def test_an_evader_trains_against_scripted_pursuers(tmp_path):
    """role='evader': the one evader is the agent, the pursuers are B-ECBVC inside the env;
    the checkpoint says so and its actor drives the evader of a fresh env."""
    a = _args(tmp_path, steps=256, eval_every=128, eval_episodes=1, role="evader")
    out = mappo.train(a, progress=False)
    cfg = json.loads((out / "config.json").read_text())
    assert (cfg["role"], cfg["opponent"], cfg["n_pursuers"]) == ("evader", "becbvc", 3)
    rows = (out / "curve.csv").read_text().strip().splitlines()[1:]
    assert [int(r.split(",")[0]) for r in rows] == [128, 256]
    assert "--role evader --opponent becbvc" in (out / "COMMAND").read_text()
    pol = make_policy("mappo", checkpoint=str(out))
    env = pursuit_env.parallel_env(scenario="two_obstacles", n_pursuers=3, pursuer_policy="becbvc")
    env.reset(seed=0)
    assert env.agents == ["evader_0"]
    a0 = pol.act(env.view("evader_0"))
    assert a0.shape == (2,) and np.isfinite(a0).all()
    r = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "evader_eval.py"), "--checkpoint", str(out),
         "--seeds", "2", "--max-time", "12"],
        capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-1500:]
    lines = dict(x.split(": ", 1) for x in r.stdout.strip().splitlines())
    assert sum(eval_counts(lines["outcomes"]).values()) == 2  # every episode ended somehow
    assert int(lines["pursuer_contacts"]) == 0  # B-ECBVC: contact-free


def eval_counts(text: str) -> dict[str, int]:
    """The ``{'outcome': count}`` line of examples/evader_eval.py, read as data."""
    counts = ast.literal_eval(text)
    assert isinstance(counts, dict), text
    return counts


def test_the_evader_side_counts_escapes_as_its_wins():
    ev, pu = mappo.MAPPOArgs(role="evader"), mappo.MAPPOArgs()
    none = dict.fromkeys(pursuit_env.INFO_KEYS, 0)
    escaped = {**none, "outcome": int(Outcome.ESCAPED)}
    captured = {**none, "outcome": int(Outcome.CAPTURED)}
    assert learner_won(ev, escaped) and not learner_won(ev, captured)
    assert learner_won(pu, captured) and not learner_won(pu, escaped)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"role": "both"}, "role must be one of"),
        ({"role": "evader", "shield_in_loop": True}, "shield_in_loop"),
        ({"role": "evader", "opponent": ""}, "opponent must be"),
    ],
)
def test_bad_role_settings_are_refused_before_anything_is_written(tmp_path, kw, match):
    with pytest.raises(ValueError, match=match):
        mappo.train(_args(tmp_path, **kw), progress=False)
    assert not (tmp_path / "run").exists()


def test_an_unknown_opponent_is_named(tmp_path):
    with pytest.raises(ValueError, match="opponent='nobody'"):
        mappo.train(_args(tmp_path, role="evader", opponent="nobody"), progress=False)
    assert not (tmp_path / "run").exists()


def test_a_run_of_the_other_role_is_not_resumed(tmp_path):
    mappo.train(_args(tmp_path, steps=128), progress=False)
    with pytest.raises(ValueError, match="role"):
        mappo.train(_args(tmp_path, steps=256, role="evader"), resume=True, progress=False)


def test_an_evader_trains_on_escapable_starts_and_is_judged_on_random_ones(tmp_path):
    """train_init='escapable' (a curriculum): the training worlds start escapable, the
    periodic evaluation from random starts; the run records it and its reward_exit."""
    from pursuit_env.metrics import escapable
    from training.common import env_kwargs

    a = _args(tmp_path, steps=256, eval_every=256, eval_episodes=1, role="evader",
              opponent="direct", train_init="escapable", reward_exit=1.0)  # fmt: skip
    assert env_kwargs(a)["init"] == "escapable" and "init" not in env_kwargs(a, training=False)
    venv = mappo.make_vec_env(a)
    venv.reset(seed=0)
    assert all(escapable(venv.params, venv.view(k, "evader_0").positions) for k in range(8))
    out = mappo.train(a, progress=False)
    cfg = json.loads((out / "config.json").read_text())
    assert (cfg["train_init"], cfg["reward_exit"]) == ("escapable", 1.0)
    assert "--train-init escapable" in (out / "COMMAND").read_text()


def test_env_workers_change_the_speed_not_the_run(tmp_path):
    """--env-workers 2 steps half the worlds in a worker process: the same checkpoint bit
    for bit as one process (an evader against B-ECBVC, two updates)."""
    kw = {"steps": 256, "role": "evader", "train_init": "escapable"}
    one = read_mappo(mappo.train(_args(tmp_path / "one", **kw), progress=False))
    two = read_mappo(mappo.train(_args(tmp_path / "two", env_workers=2, **kw), progress=False))
    assert one["updates"] == 2 == two["updates"]
    for k in one["actor"]:
        assert torch.equal(one["actor"][k], two["actor"][k]), k
    for k in one["networks"]["critic"]:
        assert torch.equal(one["networks"]["critic"][k], two["networks"]["critic"][k]), k
    with pytest.raises(ValueError, match="env_workers=9 exceeds num_envs=8"):
        mappo.check_args(_args(tmp_path, env_workers=9))
    with pytest.raises(ValueError, match="env_workers must be an integer >= 1"):
        mappo.check_args(_args(tmp_path, env_workers=0))


def test_shield_in_loop_with_env_workers_is_the_one_process_run(tmp_path):
    """The training shield reads each world's views; from a split env they come from the
    shard that holds the world (slower, the same run bit for bit)."""
    kw = {"steps": 128, "shield_in_loop": True, "shield_penalty": 0.5}
    one = read_mappo(mappo.train(_args(tmp_path / "one", **kw), progress=False))
    two = read_mappo(mappo.train(_args(tmp_path / "two", env_workers=2, **kw), progress=False))
    for k in one["actor"]:
        assert torch.equal(one["actor"][k], two["actor"][k]), k
