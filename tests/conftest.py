import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import signal

import numpy as np
import pytest

from pursuit_env.scenarios import scenario_from_dict

SCENARIOS = ["open", "dense", "two_obstacles", "corridor", "dynamic", "arena"]
DYNAMICS = ["single", "double", "triple"]


def box(x0, y0, x1, y1):
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


def scene(obstacles=(), moving=(), **kw):
    """A custom Scenario from vertex lists (each a convex obstacle)."""
    data = {"obstacles": [{"vertices": o} for o in obstacles], **kw}
    if moving:
        data["moving_obstacles"] = list(moving)
    return scenario_from_dict(data, name="test")


def sigint_default():
    """``preexec_fn``: the child gets SIGINT's default action, so Python installs its own
    handler there (a job started with ``&`` in a script inherits SIGINT ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def drive(env, commands, steps):
    """Step env with constant per-agent commands; return positions per step.

    The last step's infos of the first agent are kept in ``env.test_info``.
    """
    out = []
    for _ in range(steps):
        if not env.agents:
            break
        infos = env.step({a: np.asarray(commands[a], dtype=np.float32) for a in env.agents})[4]
        env.test_info = next(iter(infos.values()))
        out.append(env.robot_state()[0])
    return np.array(out)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
