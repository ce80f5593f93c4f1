"""Learned baselines (MADDPG, a stable-baselines3 one): not built yet."""
