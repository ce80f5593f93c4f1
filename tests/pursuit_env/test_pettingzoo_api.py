import warnings

import pytest
from pettingzoo.test import (
    api_test,
    max_cycles_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
)

import pursuit_env
from tests.conftest import DYNAMICS, SCENARIOS


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*observation space value is.*infinity.*")
        yield


@pytest.mark.parametrize("dynamics", DYNAMICS)
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_parallel_api_and_seed(scenario, dynamics):
    env = pursuit_env.parallel_env(scenario=scenario, dynamics=dynamics)
    parallel_api_test(env, num_cycles=300)
    parallel_seed_test(lambda: pursuit_env.parallel_env(scenario=scenario, dynamics=dynamics))


@pytest.mark.parametrize("dynamics", DYNAMICS)
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_aec_api_and_render(scenario, dynamics):
    api_test(pursuit_env.env(scenario=scenario, dynamics=dynamics), num_cycles=100)
    render_test(
        lambda render_mode=None: pursuit_env.env(
            scenario=scenario, dynamics=dynamics, render_mode=render_mode
        )
    )


@pytest.mark.parametrize("scenario", ["open", "dense"])
def test_api_with_scripted_evader(scenario):
    env = pursuit_env.parallel_env(scenario=scenario, evader_policy="random")
    assert "evader_0" not in env.possible_agents
    parallel_api_test(env, num_cycles=200)
    parallel_seed_test(lambda: pursuit_env.parallel_env(scenario=scenario, evader_policy="random"))


def test_max_cycles():
    max_cycles_test(pursuit_env)
