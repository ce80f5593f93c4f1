import numpy as np
import pytest

import pursuit_env
from agents import make_policy
from eval import rollout
from pursuit_env import Outcome


def _policies(env, pursuer="direct", evader="random"):
    return {
        a: make_policy(evader if a.startswith("evader") else pursuer) for a in env.possible_agents
    }


@pytest.mark.parametrize("seed", range(5))
def test_direct_pursuit_captures_random_evader_in_open(seed):
    env = pursuit_env.parallel_env(scenario="open")
    ep = rollout(env, _policies(env), seed=seed)
    assert ep.outcome == "captured"
    assert ep.capture_time == pytest.approx(ep.steps * 0.24)
    assert ep.trajectory["positions"].shape == (ep.steps + 1, 5, 2)
    assert ep.trajectory["capture_distance"][-1] <= 1.0 < ep.trajectory["capture_distance"][0]


def test_escape_terminates():
    env = pursuit_env.parallel_env(scenario="open", n_pursuers=1, space_limit=(0, 0, 5, 5))
    env.reset(seed=0, options={"positions": [[0.5, 0.5], [4.5, 4.5]]})
    for _ in range(100):
        if not env.agents:
            break
        _, rew, term, trunc, infos = env.step(
            {"pursuer_0": np.zeros(2), "evader_0": np.array([1.0, 0.0])}
        )
    assert env.outcome == "escaped"
    assert term == {"pursuer_0": True, "evader_0": True}
    assert trunc == {"pursuer_0": False, "evader_0": False}
    assert infos["evader_0"]["outcome"] == Outcome.ESCAPED
    assert rew["pursuer_0"] < -5 and rew["evader_0"] > 5  # escape penalty / bonus


def test_timeout_truncates():
    env = pursuit_env.parallel_env(scenario="open", max_time=2.4)
    env.reset(seed=1)
    steps = 0
    while env.agents:
        _, _, term, trunc, infos = env.step({a: np.zeros(2) for a in env.agents})
        steps += 1
    assert steps == 10
    assert all(trunc.values()) and not any(term.values())
    assert infos["pursuer_0"]["outcome"] == Outcome.TIMEOUT
    assert infos["pursuer_0"]["time"] == pytest.approx(2.4)


def test_capture_terminates_with_bonus():
    env = pursuit_env.parallel_env(scenario="open", n_pursuers=1)
    env.reset(seed=0, options={"positions": [[0.0, 0.0], [1.65, 0.0]]})
    _, rew, term, _, infos = env.step({"pursuer_0": np.array([1.0, 0]), "evader_0": np.zeros(2)})
    assert infos["pursuer_0"]["capture_distance"] <= 1.0
    assert all(term.values()) and env.agents == []
    assert rew["pursuer_0"] == pytest.approx(10 + 0.072)
    assert rew["evader_0"] == pytest.approx(-(10 + 0.072))


def test_progress_and_collision_rewards():
    env = pursuit_env.parallel_env(scenario="open", n_pursuers=2, space_limit=None)
    _, infos = env.reset(seed=0, options={"positions": [[0.0, 0.0], [0.7, 0.0], [10.0, 0.0]]})
    d0 = infos["pursuer_0"]["capture_distance"]
    _, rew, _, _, infos = env.step(
        {"pursuer_0": np.array([1.0, 0]), "pursuer_1": np.array([-1.0, 0]), "evader_0": np.zeros(2)}
    )
    # pursuer_1 was pushed away from the evader (d_c grew) and the two collided
    grown = infos["pursuer_0"]["capture_distance"] - d0
    assert 0 < grown < 0.072
    assert infos["pursuer_0"]["contacts_pursuer_pursuer"] == 1
    assert rew["evader_0"] == pytest.approx(grown)
    assert rew["pursuer_0"] == pytest.approx(-grown - 1.0)
    assert rew["pursuer_1"] == pytest.approx(-grown - 1.0)
    d1 = infos["pursuer_0"]["capture_distance"]
    _, rew, _, _, infos = env.step({a: np.array([0.0, 1.0]) for a in env.agents})
    progress = d1 - infos["pursuer_0"]["capture_distance"]
    assert infos["pursuer_0"]["contacts_pursuer_pursuer"] == 1  # still the same contact
    assert rew["pursuer_0"] == pytest.approx(progress, abs=1e-12)  # no new penalty


def test_own_progress_reward_is_per_pursuer():
    kw = {"scenario": "open", "n_pursuers": 2, "space_limit": None, "reward_own_progress": 2.0}
    env = pursuit_env.parallel_env(**kw)
    env.reset(seed=0, options={"positions": [[0.0, 0.0], [0.0, 5.0], [10.0, 0.0]]})
    _, rew, _, _, _ = env.step(
        {"pursuer_0": np.array([1.0, 0]), "pursuer_1": np.zeros(2), "evader_0": np.zeros(2)}
    )
    # pursuer_0 moved 0.072 m straight at the evader and is the nearest: shared + own
    assert rew["pursuer_0"] == pytest.approx(0.072 + 2 * 0.072)
    assert rew["pursuer_1"] == pytest.approx(0.072)  # shared only: it did not move
    assert rew["evader_0"] == pytest.approx(-0.072)  # the evader's reward is unchanged
    with pytest.raises(ValueError, match="reward_own_progress"):
        pursuit_env.parallel_env(scenario="open", reward_own_progress=float("nan"))


def test_clearance_reward_warns_before_contact():
    from tests.conftest import box, scene

    wall = scene([box(1.0, -5.0, 2.0, 5.0)])
    kw = {"n_pursuers": 2, "space_limit": None, "reward_clearance": 2.0}
    env = pursuit_env.parallel_env(scenario=wall, **kw, clearance_margin=0.5)
    # pursuer_0's body ends 0.2 m from the wall, pursuer_1's far from it
    env.reset(seed=0, options={"positions": [[0.5, 0.0], [-6.0, 0.0], [-3.0, 0.0]]})
    _, rew, _, _, _ = env.step({a: np.zeros(2) for a in env.agents})
    assert rew["pursuer_1"] == pytest.approx(0.0, abs=1e-12)
    assert rew["pursuer_0"] == pytest.approx(-2.0 * (1 - 0.2 / 0.5))
    assert rew["evader_0"] == pytest.approx(0.0, abs=1e-12)  # the evader's is not touched
    with pytest.raises(ValueError, match="clearance_margin must be finite and > 0"):
        pursuit_env.parallel_env(scenario="open", clearance_margin=0.0)


def test_clearance_reward_counts_teammates():
    kw = {"scenario": "open", "n_pursuers": 3, "space_limit": None, "reward_clearance": 2.0}
    env = pursuit_env.parallel_env(**kw, clearance_margin=0.5)
    r = float(env.unwrapped.params.radius[0])
    # pursuers 0 and 1 are 0.1 m apart body to body, pursuer 2 is alone
    start = [[0.0, 0.0], [2 * r + 0.1, 0.0], [0.0, 8.0], [20.0, 0.0]]
    env.reset(seed=0, options={"positions": start})
    _, rew, _, _, _ = env.step({a: np.zeros(2) for a in env.agents})
    assert rew["pursuer_0"] == pytest.approx(-2.0 * (1 - 0.1 / 0.5))
    assert rew["pursuer_1"] == pytest.approx(-2.0 * (1 - 0.1 / 0.5))
    assert rew["pursuer_2"] == pytest.approx(0.0, abs=1e-12)


def test_encirclement_reward_pays_for_closing_the_hull_only():
    kw = {"scenario": "open", "n_pursuers": 3, "space_limit": None}
    # the evader sits 2 m outside the hull's near edge (x = 0); pursuer_0 and 1 move right
    start = {"positions": [[0.0, -3.0], [0.0, 3.0], [-4.0, 0.0], [2.0, 0.0]]}
    push = {"pursuer_0": np.array([1.0, 0]), "pursuer_1": np.array([1.0, 0])}
    push |= {"pursuer_2": np.zeros(2), "evader_0": np.zeros(2)}
    plain = pursuit_env.parallel_env(**kw)
    shaped = pursuit_env.parallel_env(**kw, reward_encirclement=3.0)
    for e in (plain, shaped):
        _, infos = e.reset(seed=0, options=start)
    de0 = infos["pursuer_0"]["encirclement_distance"]
    assert de0 == pytest.approx(2.0)
    _, r0, _, _, _ = plain.step(push)
    _, r1, _, _, infos = shaped.step(push)
    de1 = infos["pursuer_0"]["encirclement_distance"]
    assert 0 < de1 < de0
    for a in ("pursuer_0", "pursuer_1", "pursuer_2"):
        assert r1[a] - r0[a] == pytest.approx(3.0 * (de0 - de1))
    assert r1["evader_0"] - r0["evader_0"] == pytest.approx(-3.0 * (de0 - de1))
    for _ in range(40):  # once encircled the term pays nothing more
        _, r0, _, _, i0 = plain.step(push)
        _, r1, _, _, i1 = shaped.step(push)
        if i0["pursuer_0"]["encirclement_distance"] < -0.5:
            break
    assert i1["pursuer_0"]["encirclement_distance"] < -0.5
    _, r0, _, _, _ = plain.step(push)
    _, r1, _, _, _ = shaped.step(push)
    assert r1["pursuer_0"] == pytest.approx(r0["pursuer_0"], abs=1e-12)


def test_end_on_contact_terminates_with_collided():
    start = {"positions": [[0.0, 0.0], [0.7, 0.0], [10.0, 0.0]]}
    drive = {"pursuer_0": np.array([1.0, 0]), "pursuer_1": np.array([-1.0, 0])}
    drive["evader_0"] = np.zeros(2)
    kw = {"scenario": "open", "n_pursuers": 2, "space_limit": None}
    env = pursuit_env.parallel_env(**kw, end_on_contact=True)
    env.reset(seed=0, options=start)
    _, rew, term, trunc, infos = env.step(drive)
    assert infos["pursuer_0"]["outcome"] == Outcome.COLLIDED and env.agents == []
    assert all(term.values()) and not any(trunc.values())
    assert rew["pursuer_0"] < -0.9  # the collision penalty still applies
    plain = pursuit_env.parallel_env(**kw)  # default: the contact is counted, play goes on
    plain.reset(seed=0, options=start)
    _, _, term, _, infos = plain.step(drive)
    assert infos["pursuer_0"]["outcome"] == Outcome.RUNNING and not any(term.values())
    with pytest.raises(ValueError, match="end_on_contact must be True or False, got 'yes'"):
        pursuit_env.parallel_env(scenario="open", end_on_contact="yes")


def test_scripted_evader_leaves_only_pursuers():
    env = pursuit_env.parallel_env(scenario="dense", evader_policy="random")
    obs, _ = env.reset(seed=0)
    assert set(obs) == {f"pursuer_{i}" for i in range(4)}
    first = env.observation_space("pursuer_0")
    assert all(env.observation_space(a) == first for a in env.possible_agents)
    p0 = env.view("evader_0").evader_position.copy()
    env.step({a: np.zeros(2) for a in env.agents})
    assert not np.array_equal(p0, env.view("evader_0").evader_position)


def test_scripted_evader_is_seeded_by_reset():
    def run():
        env = pursuit_env.parallel_env(scenario="open", evader_policy="random")
        env.reset(seed=9)
        for _ in range(30):
            env.step({a: np.zeros(2) for a in env.agents})
        return env.view("evader_0").evader_position.copy()

    assert np.array_equal(run(), run())


def test_registry_lists_policies():
    assert {"random", "direct"} <= set(pursuit_env.policy_names())
    # the names the agents' resolver makes: shielded learned pursuers, learned evaders
    assert {"mappo-shield", "sb3-shield", "learned-becbvc"} <= set(pursuit_env.policy_names())
    assert "becbvc-shield" not in pursuit_env.policy_names()  # only learned ones are shielded
    pursuit_env.register_policy("still", lambda: make_policy("direct"))
    assert "still" in pursuit_env.policy_names()
    with pytest.raises(ValueError, match="unknown policy 'nope'; registered policies"):
        pursuit_env.make_registered_policy("nope")


def test_registry_scans_entry_points_once_per_name(monkeypatch):
    from pursuit_env import registry

    calls = []
    real = registry.entry_points

    def counting(**kw):
        calls.append(kw)
        return real(**kw)

    monkeypatch.setattr(registry, "entry_points", counting)
    made = [pursuit_env.make_registered_policy("gp") for _ in range(3)]
    assert len({type(p) for p in made}) == 1 and len({id(p) for p in made}) == 3
    assert len(calls) <= 1  # one scan of the installed metadata, then the loaded factory
    pursuit_env.register_policy("gp-run-time", lambda: "run-time")
    assert pursuit_env.make_registered_policy("gp-run-time") == "run-time"
    with pytest.raises(ValueError, match="unknown policy 'nope'"):
        pursuit_env.make_registered_policy("nope")
