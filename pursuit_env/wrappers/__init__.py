"""Adapters for client libraries; each module imports its library only when imported.

* ``pursuit_env.wrappers.supersuit``: SuperSuit's one-slot-per-agent vector env, keeping
  the final step's infos and telling stable-baselines3 about time-limit truncations.
* ``pursuit_env.wrappers.sb3``: a native stable-baselines3 ``VecEnv`` on ``vector_env``.
* ``pursuit_env.wrappers.torchrl``: a TorchRL env with ``batch_size=(N,)`` on ``vector_env``.
"""
