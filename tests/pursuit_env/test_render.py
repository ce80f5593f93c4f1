import subprocess
import sys
import warnings

import numpy as np

import pursuit_env


def test_rgb_array_frame():
    env = pursuit_env.parallel_env(scenario="arena", render_mode="rgb_array")
    env.reset(seed=0)
    env.step({a: np.array([1.0, 0.0]) for a in env.agents})
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.shape[1] == 720 and frame.shape[0] < frame.shape[1]  # 16 x 8 m arena
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 4  # something was drawn
    env.close()
    env.close()


def test_no_render_mode_warns_and_imports_no_pygame():
    code = (
        "import sys, numpy as np, pursuit_env\n"
        "e = pursuit_env.parallel_env(scenario='dense')\n"
        "e.reset(seed=0)\n"
        "e.step({a: np.zeros(2) for a in e.agents})\n"
        "assert 'pygame' not in sys.modules, 'pygame imported without rendering'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
    env = pursuit_env.parallel_env(scenario="open")
    env.reset(seed=0)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        assert env.render() is None
    assert any("render mode" in str(x.message) for x in w)


def test_demo_cli_writes_gif(tmp_path):
    from eval.demo import main

    out = tmp_path / "run.gif"
    assert main(["--scenario", "open", "--max-time", "6", "--save", str(out)]) == 0
    assert out.stat().st_size > 1000
