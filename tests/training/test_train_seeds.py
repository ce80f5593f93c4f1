"""pursuit-train --seeds: one run per seed, the same as a lone run, and the aggregate curve."""

from __future__ import annotations

import csv

import pytest

from training import maddpg
from training.seeds import aggregate, parse_seeds, run_seeds


def _args(out, **kw):
    base = {
        "steps": 240,
        "learning_starts": 100,
        "batch": 32,
        "train_every": 2,
        "eval_every": 120,
        "eval_episodes": 1,
        "max_time": 8.0,
        "out": str(out),
    }
    base.update(kw)
    return maddpg.Args(**base)


def _curve(path):
    rows = list(csv.DictReader(path.open()))
    return [(r["step"], r["success_rate"], r["capture_time"]) for r in rows]  # no wall time


def test_parse_seeds():
    assert parse_seeds("0,1, 2") == [0, 1, 2]
    for bad in ("", "a,b", "1,1", "-1"):
        with pytest.raises(ValueError, match="--seeds"):
            parse_seeds(bad)


def test_each_seed_is_its_lone_run_and_the_curve_aggregates(tmp_path):
    folders = run_seeds(maddpg.train, _args(tmp_path / "multi"), [0, 1], workers=2)
    assert [f.name for f in folders] == ["seed-0", "seed-1"]
    lone = maddpg.train(_args(tmp_path / "lone", seed=1), progress=False)
    assert _curve(folders[1] / "curve.csv") == _curve(lone / "curve.csv")
    rows = list(csv.DictReader((tmp_path / "multi" / "curve.csv").open()))
    per = [_curve(f / "curve.csv") for f in folders]
    assert [int(r["step"]) for r in rows] == [120, 240]
    for k, row in enumerate(rows):
        vals = [float(p[k][1]) for p in per]
        assert float(row["success_rate_mean"]) == pytest.approx(sum(vals) / 2)
        assert float(row["success_rate_min"]) == min(vals)
        assert float(row["success_rate_max"]) == max(vals)
    assert (tmp_path / "multi" / "curve.png").stat().st_size > 1000


def test_aggregate_names_a_run_without_curve(tmp_path):
    (tmp_path / "seed-0").mkdir()
    with pytest.raises(FileNotFoundError, match="seed-0"):
        aggregate([tmp_path / "seed-0"], tmp_path)


@pytest.mark.full
def test_ray_backend_gives_the_same_runs(tmp_path):
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        a = run_seeds(maddpg.train, _args(tmp_path / "ray"), [0, 1], backend="ray")
    finally:
        ray.shutdown()
    b = run_seeds(maddpg.train, _args(tmp_path / "proc"), [0, 1], workers=1)
    assert [_curve(x / "curve.csv") for x in a] == [_curve(x / "curve.csv") for x in b]


def test_every_trainer_setting_is_a_flag_and_unused_ones_are_refused(tmp_path):
    import dataclasses

    from training import sb3

    for mod, cls in ((maddpg, maddpg.Args), (sb3, sb3.SB3Args)):
        names = {f.name for f in dataclasses.fields(cls)} - {"extra"}
        skipped = names - set(mod.CLI_FIELDS)
        assert skipped <= {"hard_starts", "hard_gap"}, skipped
    assert {"tau", "buffer", "grad_clip"} <= set(maddpg.CLI_FIELDS)
    assert {"gamma", "gae_lambda", "clip_range", "hidden"} <= set(sb3.CLI_FIELDS)
    with pytest.raises(ValueError, match="hard_starts"):
        sb3.train(sb3.SB3Args(out=str(tmp_path), hard_starts=0.5), progress=False)
    assert not any(tmp_path.iterdir())  # refused before anything was written
