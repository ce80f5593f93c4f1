"""Trainers of the learned baselines: MADDPG, PS-PPO (stable-baselines3) and MAPPO.

``training.maddpg``, ``training.sb3`` and ``training.mappo`` (on the batched env);
``pursuit-train --algo maddpg|sb3|mappo`` runs them (docs/learned.md), and
``training.rerun`` feeds a run's ``config.json`` back in (``--config``) and writes its
``COMMAND``.
"""
