"""Evaluation: episode rollouts, trial grids, tables, figures and reports."""

from eval.rollout import Episode, rollout

__all__ = ["Episode", "rollout"]
