"""act_many (pursuit_env.batch.act_all): a learned policy acts for many robots in one call,
giving each robot's own act bit for bit; the engine then steps learned sides in batches."""

from __future__ import annotations

import copy

import numpy as np
import pytest

torch = pytest.importorskip("torch")

import pursuit_env
from agents import make_policy
from agents.mappo_policy import MAPPOPursuer
from agents.networks import forward_rows, make_actor, observation_scale
from agents.shield import ShieldedPolicy
from pursuit_env.batch import act_all

PURSUERS = "checkpoints/mappo/table1-gp"
EVADER = "checkpoints/evaders/learned-becbvc"


@pytest.mark.parametrize("features", [None, (3, 4)])
def test_forward_rows_is_row_independent_and_close_to_the_network(features):
    torch.manual_seed(0)
    dim = 30
    net = make_actor(dim, 64, observation_scale(3, 4, 1.0, 1.0, 10.0), features)
    x = torch.randn(700, dim) * 5
    with torch.no_grad():
        full = forward_rows(net, x)
        for n in (1, 2, 3, 7, 64, 129, 700):
            for i in (0, n // 2, n - 1):
                alone = forward_rows(net, x[i : i + 1])
                assert torch.equal(forward_rows(net, x[:n])[i], alone[0]), (n, i)
        assert torch.allclose(full, net(x), atol=1e-5)  # the network itself, to rounding


def _views(n_worlds: int, seed: int, **kw):
    env = pursuit_env.vector_env(num_envs=n_worlds, **kw)
    env.reset(seed=seed)
    zero = {a: np.zeros((n_worlds, 2), np.float32) for a in env.agents}
    for _ in range(5):
        env.step(zero)
    return env


def test_act_many_is_each_robots_act_bit_for_bit():
    env = _views(6, 1, scenario="two_obstacles", n_pursuers=3, evader_policy="gp")
    views = [env.view(k, f"pursuer_{i}") for k in range(6) for i in range(3)]
    pols = [make_policy("mappo", checkpoint=PURSUERS) for _ in views]
    assert len({id(p.actor) for p in pols}) == 1  # one file: one shared actor
    many = MAPPOPursuer.act_many(pols, views)
    alone = np.array([p.act(v) for p, v in zip(pols, views, strict=True)])
    assert many.dtype == np.float32 and np.array_equal(many, alone)
    cp = copy.deepcopy(pols[0])
    assert cp.actor is pols[0].actor and np.array_equal(cp.act(views[3]), alone[3])
    # the shield around it: the inner actions together, each shielded on its own view
    sh = [ShieldedPolicy(make_policy("mappo", checkpoint=PURSUERS)) for _ in views]
    ref = [ShieldedPolicy(make_policy("mappo", checkpoint=PURSUERS)) for _ in views]
    got = act_all(sh, views)
    want = [p.act(v) for p, v in zip(ref, views, strict=True)]
    assert np.array_equal(np.array(got), np.array(want))
    assert [p.interventions for p in sh] == [p.interventions for p in ref]
    assert [p.steps for p in sh] == [1] * len(sh)


def test_act_all_keeps_order_across_classes_and_names_a_bad_view():
    env = _views(2, 0, scenario="two_obstacles", n_pursuers=3, evader_policy="gp")
    views = [env.view(k, f"pursuer_{i}") for k in range(2) for i in range(3)]
    mixed = [make_policy("becbvc") if i % 2 else make_policy("mappo", checkpoint=PURSUERS)
             for i in range(len(views))]  # fmt: skip
    ref = [make_policy("becbvc") if i % 2 else make_policy("mappo", checkpoint=PURSUERS)
           for i in range(len(views))]  # fmt: skip
    got = act_all(mixed, views)
    want = [p.act(v) for p, v in zip(ref, views, strict=True)]
    for g, w in zip(got, want, strict=True):
        assert np.array_equal(np.asarray(g), np.asarray(w))
    four = _views(1, 0, scenario="two_obstacles", n_pursuers=4, evader_policy="gp")
    with pytest.raises(ValueError, match="n_pursuers=3, the env has 4"):
        MAPPOPursuer.act_many([mixed[0]], [four.view(0, "pursuer_0")])


@pytest.mark.parametrize("side", ["pursuers", "evader"])
def test_a_learned_side_inside_the_vector_env_is_the_single_env_world_by_world(side):
    """The vector env runs the learned side's decisions in one call per step; each world is
    the single env (which acts robot by robot through the same policy) bit for bit."""
    if side == "pursuers":
        kw = {"pursuer_policy": "mappo", "pursuer_policy_kwargs": {"checkpoint": PURSUERS}}
    else:
        kw = {"evader_policy": "mappo", "evader_policy_kwargs": {"checkpoint": EVADER}}
    kw.update(scenario="two_obstacles", n_pursuers=3, max_time=6.0)
    n = 4
    venv = pursuit_env.vector_env(num_envs=n, **kw)
    obs, _ = venv.reset(seed=7)
    singles = [pursuit_env.parallel_env(**kw) for _ in range(n)]
    for k, env in enumerate(singles):
        o, _ = env.reset(seed=7 + k)
        for a in env.agents:
            assert np.array_equal(o[a], obs[a][k])
    rng = np.random.default_rng(0)
    for _ in range(40):
        act = {a: rng.uniform(-1, 1, (n, 2)).astype(np.float32) for a in venv.agents}
        obs, rew, term, trunc, _ = venv.step(act)
        for k, env in enumerate(singles):
            o, r, te, tr, _ = env.step({a: act[a][k] for a in env.agents})
            for a in o:
                assert (r[a], te[a], tr[a]) == (rew[a][k], term[a][k], trunc[a][k])
                if not (te[a] or tr[a]):  # else obs is the next episode's (autoreset)
                    assert np.array_equal(o[a], obs[a][k])
        if any(t.any() for t in term.values()) or any(t.any() for t in trunc.values()):
            break  # an autoreset: the worlds' next episodes are the vector env's tests'


def test_a_learned_policy_object_goes_to_the_worker_processes_of_a_split_env():
    """A MAPPOPursuer pickles as its checkpoint file, so vector_env(workers=2) takes one as
    pursuer_policy; the worlds are the one-process env's bit for bit."""
    import pickle

    pol = MAPPOPursuer(PURSUERS)
    back = pickle.loads(pickle.dumps(pol))
    assert back.path == pol.path and back.actor is pol.actor  # the same file: the cached actor
    kw = {"scenario": "two_obstacles", "n_pursuers": 3, "pursuer_policy": pol}
    one = pursuit_env.vector_env(num_envs=4, **kw)
    two = pursuit_env.vector_env(num_envs=4, workers=2, **kw)
    try:
        a, _ = one.reset(seed=2)
        b, _ = two.reset(seed=2)
        rng = np.random.default_rng(1)
        for _ in range(30):
            act = {"evader_0": rng.uniform(-1, 1, (4, 2)).astype(np.float32)}
            a, ra, *_ = one.step(act)
            b, rb, *_ = two.step(act)
            assert np.array_equal(a["evader_0"], b["evader_0"])
            assert np.array_equal(ra["evader_0"], rb["evader_0"])
    finally:
        two.close()
