import json
import math
import subprocess
import sys

import numpy as np
import pytest

torch = pytest.importorskip("torch")

import pursuit_env
from agents import make_policy
from agents.learned import load_checkpoint
from eval import rollout
from pursuit_env import encode
from training import maddpg, maddpg_nets, sb3


def _args(tmp_path, **kw):
    base = {
        "steps": 300,
        "learning_starts": 100,
        "batch": 32,
        "train_every": 1,
        "eval_every": 0,
        "max_time": 12.0,
        "out": str(tmp_path / "run"),
        "seed": 3,
    }
    base.update(kw)
    return maddpg.Args(**base)


def _rollout_steps(checkpoint):
    """Steps of a short Table I episode with ``checkpoint``'s pursuers (a random evader)."""
    env = pursuit_env.parallel_env(scenario="two_obstacles", n_pursuers=3, max_time=10.0)
    pols = {
        a: make_policy("random")
        if a == "evader_0"
        else make_policy("maddpg", checkpoint=checkpoint)
        for a in env.possible_agents
    }
    return rollout(env, pols, seed=0).steps


def test_critic_target_masks_termination_only():
    r = torch.tensor([1.0, 2.0, -1.0])
    term = torch.tensor([1.0, 0.0, 0.0])  # the third transition was truncated: bootstrap
    q = torch.tensor([10.0, 10.0, 5.0])
    y = maddpg.critic_targets(r, term, q, 0.9)
    assert torch.allclose(y, torch.tensor([1.0, 11.0, 3.5]))


def test_update_uses_the_batch_termination_flag(monkeypatch):
    seen = []
    real = maddpg.critic_targets

    def spy(reward, terminated, next_q, gamma):
        seen.append((reward.clone(), terminated.clone()))
        return real(reward, terminated, next_q, gamma)

    monkeypatch.setattr(maddpg, "critic_targets", spy)
    torch.manual_seed(0)
    model = maddpg.MADDPG(2, 5, maddpg.Args(pursuers=2))
    batch = {
        "obs": torch.zeros(4, 2, 5),
        "act": torch.zeros(4, 2, 2),
        "rew": torch.tensor([[1.0, 2.0]] * 4),
        "next_obs": torch.zeros(4, 2, 5),
        "term": torch.tensor([1.0, 0.0, 1.0, 0.0]),
    }
    model.update(batch)
    ((rew, term),) = seen  # one call for both critics: rows are pursuers
    assert torch.equal(rew, batch["rew"].t())
    assert torch.equal(term.expand(2, 4), batch["term"].expand(2, 4))


def test_stacked_networks_are_separate_per_pursuer():
    torch.manual_seed(0)
    model = maddpg.MADDPG(3, 7, maddpg.Args(pursuers=3), scale=np.full(7, 0.5, np.float32))
    obs = torch.randn(5, 3, 7)
    out = model.actors(obs)
    # the exported actor i (what execution loads) is member i of the stacked actors
    from agents.networks import make_actor

    for i in range(3):
        net = make_actor(7, 64, np.full(7, 0.5, np.float32))
        net.load_state_dict(model.actors.export(i))
        assert torch.allclose(net(obs[:, i]), out[:, i], atol=1e-6)
    # member i's output does not depend on member j's weights
    with torch.no_grad():
        model.actors.net.weights[0][1].add_(1.0)
    out2 = model.actors(obs)
    assert torch.equal(out2[:, 0], out[:, 0]) and torch.equal(out2[:, 2], out[:, 2])
    assert not torch.equal(out2[:, 1], out[:, 1])
    # gradient clipping is per member: a huge gradient on one leaves the others alone
    net = maddpg_nets.StackedMLP(2, [3, 1])  # linear: the gradient of w is the input
    x = torch.ones(2, 1, 3)
    x[1] *= 1e4
    net(x).sum().backward()

    def norm(i):
        return math.sqrt(sum(float(p.grad[i].pow(2).sum()) for p in net.parameters()))

    n0, n1 = norm(0), norm(1)
    assert n1 > 100 * n0  # the huge input gives member 1 the huge gradient
    net.clip_member_grads(10 * n0)
    assert norm(0) == pytest.approx(n0, rel=1e-6)  # untouched
    assert norm(1) == pytest.approx(10 * n0, rel=1e-3)  # clipped to the bound


def test_same_seed_same_first_updates(tmp_path):
    a = maddpg.train(_args(tmp_path / "a"), progress=False)
    b = maddpg.train(_args(tmp_path / "b"), progress=False)
    ca = load_checkpoint(a / "maddpg.pt")
    cb = load_checkpoint(b / "maddpg.pt")
    assert ca["updates"] >= 100
    na, nb = ca["networks"], cb["networks"]
    for sa, sb in zip(ca["actors"] + [na["critics"]], cb["actors"] + [nb["critics"]], strict=True):
        for k in sa:
            assert torch.equal(sa[k], sb[k]), k
    c = maddpg.train(_args(tmp_path / "c", seed=4), progress=False)
    cc = load_checkpoint(c / "maddpg.pt")
    assert not torch.equal(ca["actors"][0]["1.weight"], cc["actors"][0]["1.weight"])


def test_smoke_training_gives_a_loadable_policy(tmp_path):
    out = maddpg.train(_args(tmp_path, eval_every=150, eval_episodes=1), progress=False)
    assert (out / "curve.csv").read_text().count("\n") == 3  # header + 2 evaluations
    assert (out / "curve.png").stat().st_size > 1000
    env = pursuit_env.parallel_env(scenario="two_obstacles", n_pursuers=3, max_time=10.0)
    pols = {
        a: make_policy("random") if a == "evader_0" else make_policy("maddpg", checkpoint=out)
        for a in env.possible_agents
    }
    ep = rollout(env, pols, seed=0)
    assert ep.steps > 0


def test_bad_checkpoints_name_the_file(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match=r"checkpoint .*nothing\.pt does not exist"):
        make_policy("maddpg", checkpoint=tmp_path / "nothing.pt")
    junk = tmp_path / "junk.pt"
    junk.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(ValueError, match=r"junk\.pt is not a readable torch file"):
        make_policy("maddpg", checkpoint=junk)
    other = tmp_path / "other.pt"
    torch.save({"hello": 1}, other)
    with pytest.raises(ValueError, match=r"other\.pt is not a pursuit-maddpg-1 checkpoint"):
        make_policy("maddpg", checkpoint=other)
    monkeypatch.setenv("PURSUIT_CHECKPOINTS", str(tmp_path / "none"))  # no default to find
    with pytest.raises(ValueError, match=r"no checkpoint trained against evader 'gp'.*PATH"):
        make_policy("maddpg")
    monkeypatch.delenv("PURSUIT_CHECKPOINTS")
    out = maddpg.train(_args(tmp_path, steps=50, learning_starts=50), progress=False)
    pol = make_policy("maddpg", checkpoint=out)
    env = pursuit_env.parallel_env(scenario="two_obstacles", n_pursuers=4)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"trained with n_pursuers=3, the env has 4"):
        pol.act(env.view("pursuer_0"))
    env5 = pursuit_env.parallel_env(scenario="two_obstacles", n_pursuers=3, n_obstacle_obs=6)
    env5.reset(seed=0)
    with pytest.raises(ValueError, match=r"expects observations of size 30, the env gives 36"):
        pol.act(env5.view("pursuer_0"))


def _sb3_args(tmp_path, **kw):
    base = {
        "steps": 600,
        "n_envs": 1,
        "n_steps": 64,
        "batch": 64,
        "epochs": 2,
        "eval_every": 300,
        "eval_episodes": 1,
        "max_time": 12.0,
        "out": str(tmp_path / "sb3"),
        "seed": 3,
    }
    base.update(kw)
    return sb3.SB3Args(**base)


def test_sb3_smoke_training_gives_a_loadable_shared_policy(tmp_path):
    out = sb3.train(_sb3_args(tmp_path), progress=False)
    rows = (out / "curve.csv").read_text().strip().splitlines()
    assert rows[0].startswith("step,success_rate") and len(rows) == 3  # 2 evaluations
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["format"] == "pursuit-sb3-1" and cfg["obs_dim"] == 30 and cfg["step"] >= 600
    assert (out / "curve.png").stat().st_size > 1000
    env = pursuit_env.parallel_env(scenario="two_obstacles", n_pursuers=3, max_time=10.0)
    pols = {
        a: make_policy("random") if a == "evader_0" else make_policy("sb3", checkpoint=out)
        for a in env.possible_agents
    }
    ep = rollout(env, pols, seed=0)
    assert ep.steps > 0
    # the shared network: two pursuers with the same observation act alike, and the
    # action is the model's own deterministic prediction on the scaled observation
    pol = pols["pursuer_0"]
    env.reset(seed=1)
    view = env.view("pursuer_1")
    a = pol.act(view)
    expect, _ = pol.model.predict(encode(view) * pol.scale, deterministic=True)
    assert np.allclose(a, np.clip(expect, -1, 1))
    # resume continues from the saved step count to the new budget
    out2 = sb3.train(_sb3_args(tmp_path, steps=900), resume=True, progress=False)
    assert json.loads((out2 / "config.json").read_text())["step"] >= 900


def test_sb3_trains_an_evader_against_scripted_pursuers(tmp_path):
    """--algo sb3 --role evader: one slot per world, the evader; its checkpoint says so,
    runs as a learned evader and is resumed only in its role."""
    from agents import make_learned_evader
    from agents.checkpoints import CheckpointError
    from agents.identify import identify

    a = _sb3_args(tmp_path, role="evader", opponent="direct", n_envs=2)
    out = sb3.train(a, progress=False)
    cfg = json.loads((out / "config.json").read_text())
    assert (cfg["role"], cfg["opponent"], cfg["step"]) == ("evader", "direct", cfg["num_timesteps"])
    assert cfg["step"] >= 600
    assert identify(out).role == "evader"
    assert "--role evader --opponent direct" in (out / "COMMAND").read_text()
    pol = make_learned_evader("learned-direct", checkpoint=out)
    env = pursuit_env.parallel_env(scenario="two_obstacles", n_pursuers=3, pursuer_policy="direct")
    env.reset(seed=0)
    assert env.agents == ["evader_0"]
    assert np.isfinite(pol.act(env.view("evader_0"))).all()
    with pytest.raises(CheckpointError, match="role"):
        sb3.train(_sb3_args(tmp_path, steps=900), resume=True, progress=False)
    with pytest.raises(ValueError, match="role must be one of"):
        sb3.check_args(_sb3_args(tmp_path, role="both"))
    # the worlds in two processes: the same run, bit for bit
    two = sb3.train(_sb3_args(tmp_path / "two", role="evader", opponent="direct", n_envs=2,
                              env_workers=2), progress=False)  # fmt: skip
    other = make_learned_evader("learned-direct", checkpoint=two)
    for seed in range(3):
        env.reset(seed=seed)
        view = env.view("evader_0")
        assert np.array_equal(other.act(view), pol.act(view))
    with pytest.raises(ValueError, match=r"env_workers must be an integer in \[1, n_envs=2\]"):
        sb3.check_args(_sb3_args(tmp_path, n_envs=2, env_workers=3))
    with pytest.raises(ValueError, match="splits the native vector env"):
        sb3.check_args(_sb3_args(tmp_path, vec_env="supersuit", n_envs=2, env_workers=2))


def test_sb3_bad_checkpoints_name_the_file(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match=r"checkpoint .*sb3\.zip does not exist"):
        make_policy("sb3", checkpoint=tmp_path)
    monkeypatch.setenv("PURSUIT_CHECKPOINTS", str(tmp_path / "none"))  # no default to find
    with pytest.raises(ValueError, match=r"no checkpoint trained against evader 'gp'.*PATH"):
        make_policy("sb3")
    monkeypatch.delenv("PURSUIT_CHECKPOINTS")
    out = sb3.train(_sb3_args(tmp_path, steps=200, eval_every=0), progress=False)
    pol = make_policy("sb3", checkpoint=out / "sb3.zip")
    env = pursuit_env.parallel_env(scenario="two_obstacles", n_pursuers=4)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"trained with n_pursuers=3, the env has 4"):
        pol.act(env.view("pursuer_0"))
    env6 = pursuit_env.parallel_env(scenario="two_obstacles", n_pursuers=3, n_obstacle_obs=6)
    env6.reset(seed=0)
    with pytest.raises(ValueError, match=r"expects observations of size 30, the env gives 36"):
        pol.act(env6.view("pursuer_0"))
    (out / "sb3.zip").write_bytes(bytes(range(256)) * 4)
    with pytest.raises(ValueError, match=r"sb3\.zip is not a readable SB3 model"):
        make_policy("sb3", checkpoint=out)
    (out / "config.json").write_text("{not json")
    with pytest.raises(ValueError, match=r"config\.json is not readable JSON"):
        make_policy("sb3", checkpoint=out)
    (out / "config.json").write_text('{"format": "other"}')
    with pytest.raises(ValueError, match=r"config\.json is not a pursuit-sb3-1 config"):
        make_policy("sb3", checkpoint=out)


def test_cli_dispatches_on_algo(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "training.cli", "--algo", "ppo"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 2 and "--algo must be maddpg, sb3 or mappo, got 'ppo'" in r.stderr
    r = subprocess.run(
        [sys.executable, "-m", "training.cli", "--algo", "sb3", "--help"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 0 and "--n-envs" in r.stdout and "parameter-sharing" in r.stdout


def test_shared_actor_exports_exact_per_pursuer_actors():
    from agents.networks import make_actor

    torch.manual_seed(0)
    n, d = 3, 30
    scale = np.linspace(0.1, 2.0, d)
    shared = maddpg_nets.SharedActors(n, d, 16, scale)
    obs = torch.randn(5, n, d)
    joint = shared(obs)  # (5, n, 2)
    for i in range(n):
        net = make_actor(d, 16, scale)
        net.load_state_dict(shared.export(i))
        torch.testing.assert_close(net(obs[:, i]), joint[:, i], rtol=1e-6, atol=1e-6)
    assert not torch.allclose(joint[:, 0], joint[:, 1])  # the index does change the action
    critic = maddpg_nets.SharedCritic(n, d, 16, scale)
    act = torch.rand(5, n, 2)
    q = critic(obs, act)
    per = critic(obs, act[None].expand(n, -1, -1, -1))
    assert q.shape == (n, 5)
    torch.testing.assert_close(q, per)


def test_shared_training_smoke_and_resume_guard(tmp_path):
    out = maddpg.train(_args(tmp_path, share=True), progress=False)
    ck = load_checkpoint(out / "maddpg.pt")
    assert ck["config"]["share"] is True and len(ck["actors"]) == 3
    assert _rollout_steps(out) > 0
    with pytest.raises(ValueError, match="share"):
        maddpg.train(_args(tmp_path, share=False, steps=400), resume=True, progress=False)


def _gaps(env, pos):
    """Body gaps [m] of every pursuer to the obstacles and to every other body."""
    from pursuit_env.geometry import EdgeSet

    p = env.unwrapped.params
    parts = [np.asarray(q) for o in p.scenario.obstacles for q in o.parts]
    parts += [m.vertices + np.array(m.offset(0.0)) for m in p.scenario.moving_obstacles]
    d_obs = EdgeSet(parts).distances(pos)[0].min(axis=1) - p.radius
    d_pair = np.hypot(*(pos[:, None] - pos[None]).transpose(2, 0, 1))
    d_pair -= p.radius[:, None] + p.radius[None]
    np.fill_diagonal(d_pair, np.inf)
    return d_obs, d_pair


@pytest.mark.parametrize("scenario", ["two_obstacles", "dense", "corridor", "dynamic"])
def test_hard_starts_are_valid_and_hard(scenario):
    from training.common import EnvArgs, hard_start, make_env

    env = make_env(EnvArgs(scenario=scenario))
    p = env.unwrapped.params
    clear, n = p.config.spawn_clearance, p.n_pursuers
    rng = np.random.default_rng(5)
    kinds = {"obstacle": 0, "teammate": 0}
    for seed in range(60):
        env.reset(seed=seed)
        before = np.array(env.unwrapped.view("pursuer_0").positions)
        pos = hard_start(env, rng, gap=0.8)
        assert pos is not None
        moved = np.flatnonzero(np.any(pos != before, axis=1))
        assert len(moved) == 1 and moved[0] < n  # one pursuer, never the evader
        i = int(moved[0])
        d_obs, d_pair = _gaps(env, pos)
        assert d_obs.min() >= clear - 1e-9  # the spawn rules still hold
        assert d_pair.min() >= clear - 1e-9
        assert np.hypot(*(pos[i] - pos[n])) >= p.radius[i] + p.radius[n] + clear + 1.0 - 1e-9
        near_obs = d_obs[i] <= 0.8 + 1e-9
        near_mate = d_pair[i, :n].min() <= 0.8 + 1e-9
        assert near_obs or near_mate  # it is hard: a wall or a teammate within the gap
        kinds["obstacle" if near_obs else "teammate"] += 1
        env.reset(options={"positions": pos})  # and the env starts from it
        assert np.array_equal(env.unwrapped.view("pursuer_0").positions, pos)
    assert min(kinds.values()) >= 10  # both kinds occur


def test_hard_starts_validate_the_gap_and_leave_plain_runs_alone(tmp_path):
    from training.common import EnvArgs, hard_start, make_env, training_reset

    env = make_env(EnvArgs())
    env.reset(seed=0)
    with pytest.raises(ValueError, match="hard_gap"):
        hard_start(env, np.random.default_rng(0), gap=0.1)
    a, _ = training_reset(env, 4, EnvArgs(), np.random.default_rng(0))
    b, _ = env.reset(seed=4)
    assert all(np.array_equal(a[k], b[k]) for k in a)  # hard_starts = 0: a plain reset
    hard = EnvArgs(hard_starts=1.0)
    c, _ = training_reset(env, 4, hard, np.random.default_rng(0))
    assert any(not np.array_equal(c[k], b[k]) for k in c)
    run = maddpg.train(_args(tmp_path, hard_starts=0.5, max_time=3.0), progress=False)
    assert json.loads((run / "config.json").read_text())["hard_starts"] == 0.5


def test_range_features_are_the_ranges_and_closing_speeds():
    """On real observations: the features equal ranges and approach speeds from the state."""
    from agents.networks import n_range_features, range_features

    env = pursuit_env.parallel_env(scenario="two_obstacles", n_pursuers=3, evader_policy="random")
    obs, _ = env.reset(seed=2)
    rng = np.random.default_rng(0)
    for _ in range(30):  # moving robots: non-zero velocities
        obs, *_ = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
    u = env.unwrapped
    n, k = 3, u.config.n_obstacle_obs
    f = range_features(n, k)
    assert n_range_features(n, k) == 2 * (n + k)
    seen = 0
    for i, name in enumerate(env.agents):
        v = u.view(name)
        x = torch.as_tensor(obs[name])
        out = f(x)[len(x) :].numpy()
        r, closing = out[: n + k], out[n + k :]
        me, vel = v.positions[i], v.velocities[i]
        others = [n] + [j for j in range(n) if j != i]  # the evader, then teammates
        for s, j in enumerate(others):
            off = v.positions[j] - me
            assert r[s] == pytest.approx(np.hypot(*off), rel=1e-5)
            # approaching when the gap shrinks: -(d/dt)|p_j - p_i|
            rate = -np.dot(off, v.velocities[j] - vel) / np.hypot(*off)
            assert closing[s] == pytest.approx(rate, abs=1e-5)
        flags = obs[name][6 + 4 * n + 2 :: 3]
        seen += int(flags.sum())
        for s in range(k):
            off = obs[name][6 + 4 * n + 3 * s : 8 + 4 * n + 3 * s]
            assert r[n + s] == pytest.approx(np.hypot(*off), abs=1e-5)
            want = np.dot(off, vel) / np.hypot(*off) if flags[s] else 0.0
            assert closing[n + s] == pytest.approx(want, abs=1e-4)
    assert seen >= 1  # some pursuer has the block or the hexagon within sensing range


@pytest.mark.parametrize("share", [False, True])
def test_range_feature_actors_export_exactly_and_train(tmp_path, share):
    from agents.networks import make_actor

    torch.manual_seed(0)
    n, k = 3, 4
    d = 6 + 4 * n + 3 * k
    scale = np.linspace(0.1, 2.0, d)
    cls = maddpg_nets.SharedActors if share else maddpg_nets.Actors
    actors = cls(n, d, 16, scale, (n, k))
    obs = torch.randn(5, n, d)
    joint = actors(obs)
    for i in range(n):
        net = make_actor(d, 16, scale, (n, k))
        net.load_state_dict(actors.export(i))
        torch.testing.assert_close(net(obs[:, i]), joint[:, i], rtol=1e-6, atol=1e-6)
    out = maddpg.train(_args(tmp_path, range_features=True, share=share), progress=False)
    ck = load_checkpoint(out / "maddpg.pt")
    assert ck["config"]["features"] == [n, k]
    env = pursuit_env.parallel_env(scenario="two_obstacles", n_pursuers=3, max_time=10.0)
    pol = make_policy("maddpg", checkpoint=out)
    obs_env, _ = env.reset(seed=1)
    view = env.unwrapped.view("pursuer_1")
    net = make_actor(d, 64, ck["config"]["obs_scale"], (n, k))
    net.load_state_dict(ck["actors"][1])
    want = net(torch.as_tensor(obs_env["pursuer_1"])[None])[0].detach().numpy()
    np.testing.assert_allclose(pol.act(view), want, rtol=1e-6)
    with pytest.raises(ValueError, match="range_features"):
        maddpg.train(_args(tmp_path, range_features=False, share=share, steps=400), resume=True)


def _batch(n=3, d=30, b=16, seed=0):
    g = torch.Generator().manual_seed(seed)
    return {
        "obs": torch.randn(b, n, d, generator=g),
        "act": torch.rand(b, n, 2, generator=g) * 2 - 1,
        "rew": torch.randn(b, n, generator=g),
        "next_obs": torch.randn(b, n, d, generator=g),
        "term": (torch.rand(b, generator=g) < 0.3).float(),
    }


def test_twin_critics_bootstrap_from_the_smaller_target(monkeypatch):
    seen = []
    real = maddpg.critic_targets

    def spy(reward, terminated, next_q, gamma):
        seen.append(next_q.clone())
        return real(reward, terminated, next_q, gamma)

    monkeypatch.setattr(maddpg, "critic_targets", spy)
    torch.manual_seed(0)
    model = maddpg.MADDPG(3, 30, maddpg.Args(pursuers=3, twin_critics=True))
    batch = _batch()
    with torch.no_grad():
        both = model.critics_t.both(batch["next_obs"], model.actors_t(batch["next_obs"]))
    assert both.shape == (2, 3, 16)
    assert not torch.allclose(both[0], both[1])  # two independently initialised critics
    model.update(batch)
    (next_q,) = seen
    torch.testing.assert_close(next_q, torch.minimum(both[0], both[1]))
    assert (next_q < both[0]).any() and (next_q < both[1]).any()  # each is the min somewhere
    # both critics learn: each moves towards the same target
    before = [p.clone() for p in model.critics.net2.parameters()]
    model.update(batch)
    assert any(
        not torch.equal(a, b) for a, b in zip(before, model.critics.net2.parameters(), strict=True)
    )


def test_policy_delay_and_target_noise():
    torch.manual_seed(0)
    model = maddpg.MADDPG(3, 30, maddpg.Args(pursuers=3, policy_delay=2))
    batch = _batch()
    a0 = [p.clone() for p in model.actors.parameters()]
    t0 = [p.clone() for p in model.critics_t.parameters()]
    stats = model.update(batch)  # first call: critics only
    assert "actor_loss_0" not in stats
    assert all(torch.equal(a, b) for a, b in zip(a0, model.actors.parameters(), strict=True))
    assert all(torch.equal(a, b) for a, b in zip(t0, model.critics_t.parameters(), strict=True))
    stats = model.update(batch)  # second: actors and targets too
    assert "actor_loss_0" in stats
    assert any(not torch.equal(a, b) for a, b in zip(a0, model.actors.parameters(), strict=True))
    assert any(not torch.equal(a, b) for a, b in zip(t0, model.critics_t.parameters(), strict=True))
    with pytest.raises(ValueError, match="policy_delay"):
        maddpg.MADDPG(3, 30, maddpg.Args(pursuers=3, policy_delay=0))
    with pytest.raises(ValueError, match="twin_critics"):
        maddpg.MADDPG(3, 30, maddpg.Args(pursuers=3, twin_critics=True, share=True))

    def first_loss(noise, seed):
        torch.manual_seed(0)
        m = maddpg.MADDPG(3, 30, maddpg.Args(pursuers=3, target_noise=noise))
        torch.manual_seed(seed)
        return m.update(batch)["critic_loss_0"]

    assert first_loss(0.2, 1) == first_loss(0.2, 1)  # seeded: reproducible
    assert first_loss(0.2, 1) != first_loss(0.0, 1)  # the noise reaches the target
    assert first_loss(0.0, 1) == first_loss(0.0, 2)  # and nothing else draws


def test_twin_training_smoke_and_resume_guard(tmp_path):
    args = _args(tmp_path, twin_critics=True, target_noise=0.2, policy_delay=2)
    out = maddpg.train(args, progress=False)
    ck = load_checkpoint(out / "maddpg.pt")
    assert ck["config"]["twin_critics"] is True
    assert _rollout_steps(out) > 0
    with pytest.raises(ValueError, match="twin_critics"):
        maddpg.train(_args(tmp_path, steps=400), resume=True, progress=False)


def test_body_margin_inflates_training_bodies_only(monkeypatch):
    from training import common

    args = common.EnvArgs(body_margin=0.05)
    train_env = common.make_env(args)
    true_env = common.make_env(args, training=False)
    np.testing.assert_allclose(train_env.unwrapped.params.radius, [0.35, 0.35, 0.35, 0.3])
    np.testing.assert_allclose(true_env.unwrapped.params.radius, [0.3, 0.3, 0.3, 0.3])
    with pytest.raises(ValueError, match="body_margin"):
        common.make_env(common.EnvArgs(body_margin=-0.1))
    made = []
    real = common.make_env

    def spy(a, training=True):
        made.append(training)
        return real(a, training)

    monkeypatch.setattr(common, "make_env", spy)
    common.evaluate(lambda o: np.zeros((len(o), 2), np.float32), common.EnvArgs(max_time=1.0), 1, 0)
    assert made == [False]  # periodic evaluations judge the true bodies
    # a contact of the inflated body ends a training episode 5 cm before the true one
    start = np.array([[2.0, 2.0], [2.0 + 0.66, 2.0], [10.0, 18.0], [15.0, 3.0]])  # gap 6 cm
    for margin, touched in ((0.05, True), (0.0, False)):
        env = common.make_env(common.EnvArgs(body_margin=margin, evader="random"))
        env.reset(seed=0, options={"positions": start})
        _, _, term, _, infos = env.step({a: np.zeros(2) for a in env.agents})
        c = infos["pursuer_0"]["contacts_pursuer_pursuer"] if infos else 1
        assert (c >= 1) == touched and any(term.values()) == touched
