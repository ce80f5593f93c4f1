"""Seeded trial runner shared by the statistical tests (CI runs a sample, full = more)."""

from __future__ import annotations

import os

import pursuit_env
from agents import make_policy
from eval import rollout

FULL = os.environ.get("PURSUIT_FULL") == "1"


def run(scenario, evader, seed, pursuer="becbvc", pursuer_kw=None, evader_kw=None, **env_kw):
    env = pursuit_env.parallel_env(scenario=scenario, **env_kw)
    policies = {
        a: make_policy(evader, **(evader_kw or {}))
        if a.startswith("evader_")
        else make_policy(pursuer, **(pursuer_kw or {}))
        for a in env.possible_agents
    }
    return rollout(env, policies, seed=seed), env
