"""stable-baselines3 PPO trains an evader against scripted B-ECBVC pursuers.

The env is ``pursuit_env.gym_env(role="evader")``, a plain ``gymnasium.Env``: the
pursuers are B-ECBVC controllers acting inside it (``pursuer_policy="becbvc"``), the
evader ``evader_0`` is the one learning robot. No wrapper or glue: SB3 takes the env as
it is.

Usage::

    python examples/sb3_evader.py                       # 4,096 steps, ~2 minutes
    python examples/sb3_evader.py --steps 50000 --out runs/sb3_evader

B-ECBVC decides for every pursuer at every step inside ``env.step``; the env's step with
its three pursuers' decisions took ~2 ms here, and PPO's updates most of the run (a
cProfile of 1,024 steps on 2 shared cores: 2.2 s in ``env.step``, 40 s in ``PPO.train``).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

import pursuit_env


def make_env(seed: int = 0, max_time: float = 60.0) -> Any:
    """The evader's Gymnasium env: 3 B-ECBVC pursuers in ``two_obstacles``.

    ``max_time``: the episode's time limit [s].
    """
    env = pursuit_env.gym_env(
        role="evader",
        scenario="two_obstacles",
        n_pursuers=3,
        pursuer_policy="becbvc",
        max_time=max_time,
    )
    env.reset(seed=seed)
    return env


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Train PPO on the evader's env, then run one greedy episode; returns what happened.

    The dict holds ``steps`` (env steps trained), ``episode_return``, ``episode_steps``
    and ``outcome`` of the evaluation episode, and ``model`` (the saved zip's path, or
    None without ``--out``).
    """
    from stable_baselines3 import PPO

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=4096, help="env steps to train (default 4096)")
    ap.add_argument("--n-steps", type=int, default=512, help="PPO rollout length (default 512)")
    ap.add_argument("--seed", type=int, default=0, help="seed of env and PPO (default 0)")
    ap.add_argument("--max-time", type=float, default=60.0, help="episode limit [s] (default 60)")
    ap.add_argument("--out", default=None, help="folder to save the model in (default: none)")
    a = ap.parse_args(argv)
    env = make_env(a.seed, a.max_time)
    model = PPO(
        "MlpPolicy", env, n_steps=a.n_steps, batch_size=min(64, a.n_steps), seed=a.seed,
        verbose=0, device="cpu",
    )  # fmt: skip
    model.learn(total_timesteps=a.steps)
    saved = None
    if a.out is not None:
        out = Path(a.out)
        out.mkdir(parents=True, exist_ok=True)
        saved = out / "evader_ppo.zip"
        model.save(saved)
    obs, info = env.reset(seed=a.seed + 1)
    total, steps, done = 0.0, 0, False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        steps += 1
        done = terminated or truncated
    outcome = pursuit_env.Outcome(int(info["outcome"])).label
    print(f"trained {model.num_timesteps} steps; greedy episode: {outcome} after {steps} steps, "
          f"return {total:.3f}")  # fmt: skip
    env.close()
    return {
        "steps": int(model.num_timesteps),
        "episode_return": float(total),
        "episode_steps": steps,
        "outcome": outcome,
        "model": None if saved is None else str(saved),
        "final_observation": np.asarray(obs),
    }


if __name__ == "__main__":
    main()
