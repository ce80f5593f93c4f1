"""pursuit-train as a researcher meets it: the help, --config, COMMAND; pursuit-demo --checkpoint.

A tiny MADDPG run (the smallest budget of tests/training/test_training.py) is recorded once; its
``config.json`` and ``COMMAND`` are fed back and must give the same checkpoint bytes and
the same curve (every column but the wall time, which is a measurement).
"""

import csv
import dataclasses
import importlib
import json
import os
import pkgutil
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")

import training
from agents.checkpoints import CheckpointError
from agents.identify import identify
from agents.mappo_policy import read_mappo
from training import cli, rerun

ROOT = Path(__file__).resolve().parents[2]

TINY = [
    "--steps", "300", "--learning-starts", "100", "--batch", "32", "--train-every", "1",
    "--eval-every", "150", "--eval-episodes", "1", "--max-time", "12", "--seed", "3",
]  # fmt: skip
"""The smallest MADDPG budget tests/training/test_training.py trains (two evaluations)."""


def _call(main, argv, capsys):
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def _curve(folder):
    """curve.csv without its wall_time column (seconds it took: not part of the result)."""
    with (folder / "curve.csv").open() as f:
        return [{k: v for k, v in row.items() if k != "wall_time"} for row in csv.DictReader(f)]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A tiny MADDPG run made by ``pursuit-train`` into a folder whose name needs quoting."""
    out = tmp_path_factory.mktemp("rec") / "my run's out"
    code = cli.main([*TINY, "--out", str(out), "--quiet"])
    assert code == 0
    return {
        "out": out,
        "ckpt": (out / "maddpg.pt").read_bytes(),
        "curve": _curve(out),
        "config": json.loads((out / "config.json").read_text()),
    }


# ---------------------------------------------------------------- help
def test_top_level_help_lists_every_algorithm_and_how_to_see_its_flags(capsys):
    trainers = set()
    for m in pkgutil.iter_modules(training.__path__):
        mod = importlib.import_module(f"training.{m.name}")
        if hasattr(mod, "CLI_FIELDS") and hasattr(mod, "train") and hasattr(mod, "main"):
            trainers.add(mod.__name__)
    assert trainers == {mod for mod, _ in cli.ALGOS.values()}  # every trainer is an --algo
    for argv in (["--help"], ["-h"]):
        code, out, _ = _call(cli.main, argv, capsys)
        assert code == 0
        for algo in cli.ALGOS:
            assert f"pursuit-train --algo {algo} --help" in out, algo
            assert any(line.split()[:1] == [algo] for line in out.splitlines()), algo
        assert "--config" in out and "COMMAND" in out
    for algo in cli.ALGOS:
        code, out, _ = _call(cli.main, ["--algo", algo, "--help"], capsys)
        assert code == 0 and out.startswith(f"usage: pursuit-train --algo {algo}"), out[:80]


@pytest.mark.parametrize("algo", list(cli.ALGOS))
def test_every_flag_of_every_algorithm_has_help_with_its_default(algo):
    mod = cli.trainer(algo)
    ap = mod.parser()
    flags = {a.dest: a for a in ap._actions if a.dest != "help"}
    assert set(mod.CLI_FIELDS) <= set(flags)
    for dest, action in flags.items():
        assert action.help and action.help.strip(), f"--{dest} has no help"
    for f in mod.CLI_FIELDS:
        text = flags[f].help
        assert "(default: %(default)s)" in text, f
        assert text.split("(default:")[0].strip(), f"--{f}: only a default, no description"
    shown = " ".join(ap.format_help().split())
    for f in mod.CLI_FIELDS:
        assert f"(default: {ap.get_default(f)})" in shown, f


# ---------------------------------------------------------------- --config and COMMAND
def test_config_reruns_the_recorded_run_to_the_same_bytes(recorded, capsys):
    out = recorded["out"]
    (out / "maddpg.pt").unlink()
    code, _, err = _call(cli.main, ["--config", str(out / "config.json"), "--quiet"], capsys)
    assert code == 0, err
    assert (out / "maddpg.pt").read_bytes() == recorded["ckpt"]
    assert _curve(out) == recorded["curve"]
    assert len(recorded["curve"]) == 2


def test_flags_beside_config_override_it(recorded, tmp_path, capsys):
    other = tmp_path / "other"
    argv = ["--config", str(recorded["out"] / "config.json"), "--out", str(other)]
    code, _, err = _call(cli.main, [*argv, "--seed", "4", "--eval-every", "0", "--quiet"], capsys)
    assert code == 0, err
    cfg = json.loads((other / "config.json").read_text())
    changed = {k for k in cfg if cfg[k] != recorded["config"][k]}
    assert changed == {"seed", "eval_every", "out"}
    assert cfg["seed"] == 4 and cfg["eval_every"] == 0 and cfg["steps"] == 300
    assert (other / "maddpg.pt").read_bytes() != recorded["ckpt"]  # another seed, another run


def test_command_file_is_written_and_running_it_reproduces_the_run(recorded, tmp_path):
    out = recorded["out"]
    text = (out / "COMMAND").read_text()
    assert text.endswith("\n") and text.count("\n") == 1
    argv = shlex.split(text)
    assert argv[:3] == ["pursuit-train", "--algo", "maddpg"]
    assert argv[argv.index("--out") + 1] == str(out)
    assert not list(out.glob(".COMMAND.*"))  # written atomically: no temporary left
    (out / "maddpg.pt").unlink()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    r = subprocess.run(
        [sys.executable, "-m", "training.cli", *argv[1:], "--quiet"],
        capture_output=True, text=True, env=env, cwd=tmp_path, check=False, timeout=600,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert (out / "maddpg.pt").read_bytes() == recorded["ckpt"]
    assert _curve(out) == recorded["curve"]


def test_seeds_runs_get_their_commands(tmp_path, capsys):
    from training import maddpg

    out = tmp_path / "seeds"
    argv = [*TINY, "--out", str(out), "--seeds", "0,1", "--workers", "1", "--quiet"]
    code, _, err = _call(cli.main, argv, capsys)
    assert code == 0, err
    top = shlex.split((out / "COMMAND").read_text())
    assert top[-2:] == ["--seeds", "0,1"]
    assert top[top.index("--out") + 1] == str(out)
    for s in (0, 1):
        one = shlex.split((out / f"seed-{s}" / "COMMAND").read_text())
        a = maddpg.parser().parse_args(one[1:])
        assert a.seed == s and a.out == str(out / f"seed-{s}") and a.seeds is None
        assert a.steps == 300 and a.batch == 32


def test_command_line_round_trips_every_value():
    from training import mappo

    args = mappo.MAPPOArgs(
        scenario="a b.toml", lr=1e-5, gamma=0.1 + 0.2, value_norm=False, seed=7, out="x y"
    )
    argv = shlex.split(rerun.command_line("mappo", args, mappo.CLI_FIELDS))
    a = mappo.parser().parse_args(argv[1:])
    back = mappo.MAPPOArgs(**{f: getattr(a, f) for f in mappo.CLI_FIELDS})
    assert back == args


def test_mappo_config_reruns_the_same_networks(tmp_path, capsys):
    small = ["--algo", "mappo", "--steps", "128", "--num-envs", "8", "--n-steps", "16"]
    small += ["--eval-every", "0", "--max-time", "12", "--seed", "3", "--quiet"]
    a, b = tmp_path / "a", tmp_path / "b"
    assert _call(cli.main, [*small, "--out", str(a)], capsys)[0] == 0
    code, _, err = _call(
        cli.main, ["--config", str(a / "config.json"), "--out", str(b), "--quiet"], capsys
    )
    assert code == 0, err
    ca, cb = read_mappo(a), read_mappo(b)
    for k in ca["actor"]:
        assert torch.equal(ca["actor"][k], cb["actor"][k]), k
    for k in ca["networks"]["critic"]:
        assert torch.equal(ca["networks"]["critic"][k], cb["networks"]["critic"][k]), k
    ka = {k: v for k, v in ca["config"].items() if k != "out"}
    assert ka == {k: v for k, v in cb["config"].items() if k != "out"}


def test_sb3_config_reruns_the_same_policy(tmp_path, capsys):
    from agents.sb3_policy import SB3_WEIGHTS, read_sb3_weights

    small = ["--algo", "sb3", "--steps", "200", "--n-envs", "1", "--n-steps", "64"]
    small += ["--batch", "64", "--epochs", "2", "--eval-every", "0", "--max-time", "12"]
    a, b = tmp_path / "a", tmp_path / "b"
    assert _call(cli.main, [*small, "--seed", "3", "--out", str(a), "--quiet"], capsys)[0] == 0
    code, _, err = _call(
        cli.main, ["--config", str(a / "config.json"), "--out", str(b), "--quiet"], capsys
    )
    assert code == 0, err
    wa, wb = (read_sb3_weights(d / "sb3.zip", SB3_WEIGHTS) for d in (a, b))
    for k in wa["policy"]:
        assert torch.equal(wa["policy"][k], wb["policy"][k]), k
    ka, kb = (json.loads((d / "config.json").read_text()) for d in (a, b))
    assert {k: v for k, v in ka.items() if k != "out"} == {
        k: v for k, v in kb.items() if k != "out"
    }


def test_shipped_configs_are_accepted():
    found = [*(ROOT / "checkpoints").glob("*/table1-*/config.json"),
             *(ROOT / "checkpoints").glob("evaders/learned-*/config.json")]  # fmt: skip
    assert any("evaders" in p.parts for p in found)
    for path in sorted(found):
        data = rerun.read_config(path)
        algo = rerun.config_algo(data, path)
        mod = cli.trainer(algo)
        cls = next(v for k, v in vars(mod).items() if k.endswith("Args") and k != "EnvArgs")
        values = rerun.config_values(data, path, algo, cls, mod.CLI_FIELDS)
        assert values["out"] == str(path.parent.relative_to(ROOT)), path
        assert values["seed"] == 0 and values["steps"] == data["steps"]


BAD_CONFIGS = [
    ("missing", None, "no such file"),
    ("notjson", "{steps: 1", "not JSON"),
    ("nan", '{"max_time": NaN}', "NaN is not a JSON number"),
    ("list", "[1, 2]", "not a JSON object"),
    ("binary", b"\xff\xfe\x00", "cannot be read"),
    ("unknown_key", '{"stepz": 100}', "'stepz' is not a flag of pursuit-train --algo maddpg"),
    ("other_algo_key", '{"algo": "mappo", "lr_actor": 0.1}', "'lr_actor' is not a flag"),
    ("str_for_int", '{"steps": "100"}', "steps='100' must be an integer"),
    ("float_for_int", '{"steps": 100.0}', "steps=100.0 must be an integer"),
    ("int_for_bool", '{"end_on_contact": 1}', "end_on_contact=1 must be true or false"),
    ("bool_for_float", '{"gamma": true}', "gamma=True must be a number"),
    ("bad_seed", '{"seed": -1}', "seed=-1 must be an integer >= 0"),
    ("bad_algo", '{"algo": "dqn"}', "algo='dqn' is not one of"),
    ("contradiction", '{"algo": "mappo"}', "records a mappo run; --algo sb3 contradicts it"),
    ("retired", '{"algo": "mappo", "vec_backend": "loop"}', "vec_backend='loop' is no longer"),
    ("extra_not_dict", '{"extra": [1]}', "extra=[1] must be an object"),
    ("bad_value", '{"pursuers": 0}', "n_pursuers must be an integer >= 1, got 0"),
]


@pytest.mark.parametrize(
    ("name", "content", "needle"), BAD_CONFIGS, ids=[c[0] for c in BAD_CONFIGS]
)
def test_bad_config_files_are_refused_in_one_line(tmp_path, capsys, name, content, needle):
    path = tmp_path / f"{name}.json"
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        path.write_text(content)
    out = tmp_path / "never"
    argv = ["--config", str(path), "--out", str(out), "--quiet"]
    if name == "contradiction":
        argv += ["--algo", "sb3"]
    code, _, err = _call(cli.main, argv, capsys)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("pursuit-train") and ": error: " in lines[0], lines[0]
    assert str(path) in lines[0] and needle in lines[0], lines[0]
    assert not out.exists()


def test_an_abbreviated_config_flag_is_refused_not_ignored(recorded, tmp_path, capsys):
    out = tmp_path / "never"
    argv = ["--conf", str(recorded["out"] / "config.json"), "--out", str(out), "--quiet"]
    code, _, err = _call(cli.main, argv, capsys)
    assert code == 2 and "write --config in full" in err and not out.exists()


def test_config_that_is_a_folder_is_refused(tmp_path, capsys):
    code, _, err = _call(cli.main, ["--config", str(tmp_path), "--quiet"], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and str(tmp_path) in err


def test_config_algo_reads_the_recorded_names():
    assert rerun.config_algo({}, "f") == "maddpg"
    assert rerun.config_algo({"algo": "ppo"}, "f") == "sb3"
    assert rerun.config_algo({"format": "pursuit-sb3-1"}, "f") == "sb3"
    assert rerun.config_algo({}, "f", "mappo") == "mappo"
    with pytest.raises(ValueError, match="contradicts"):
        rerun.config_algo({"algo": "mappo"}, "f", "maddpg")


def test_command_names_env_keywords_no_flag_carries(tmp_path):
    from training import maddpg

    args = maddpg.Args(extra={"n_obstacle_obs": 2})
    path = rerun.write_command(tmp_path, "maddpg", args, maddpg.CLI_FIELDS)
    lines = path.read_text().splitlines()
    assert lines[0].startswith("pursuit-train --algo maddpg ")
    assert lines[1].startswith("#") and "n_obstacle_obs" in lines[1]
    plain = rerun.write_command(tmp_path, "maddpg", maddpg.Args(), maddpg.CLI_FIELDS)
    assert len(plain.read_text().splitlines()) == 1
    tokens = set(shlex.split(lines[0]))
    for f in (x.name for x in dataclasses.fields(maddpg.Args) if x.name != "extra"):
        flag = f.replace("_", "-")
        assert {f"--{flag}", f"--no-{flag}"} & tokens, f  # every setting, explicitly


# ---------------------------------------------------------------- pursuit-demo --checkpoint
def test_identify_says_role_and_method(recorded, tmp_path):
    info = identify(recorded["out"])
    assert (info.role, info.method, info.path.name) == ("pursuer", "maddpg", "maddpg.pt")
    assert info.config["seed"] == 3
    for method in ("maddpg", "sb3", "mappo"):
        shipped = ROOT / "agents" / "shipped" / method / "table1-gp.pt"
        got = identify(shipped)
        assert (got.role, got.method) == ("pursuer", method)
        assert got.config.get("evader") == "gp"
    (tmp_path / "notes.txt").write_text("not a checkpoint")
    with pytest.raises(CheckpointError, match=r"notes\.txt is not a readable torch file"):
        identify(tmp_path / "notes.txt")
    with pytest.raises(CheckpointError, match="is not a training folder"):
        identify(tmp_path)
    with pytest.raises(CheckpointError, match="does not exist"):
        identify(tmp_path / "nope.pt")


def test_demo_checkpoint_watches_a_trained_policy(recorded, tmp_path, capsys):
    from eval.demo import main

    gif = tmp_path / "x.gif"
    argv = ["--checkpoint", str(recorded["out"]), "--save", str(gif), "--max-time", "1"]
    code, out, err = _call(main, argv, capsys)
    assert code == 0, err
    assert gif.stat().st_size > 1000 and out.startswith("outcome=")


@pytest.mark.parametrize(
    ("make", "extra", "needle"),
    [
        (lambda d, rec: d / "config.json", [], "is not a readable torch file"),
        (lambda d, rec: d, [], "is not a training folder"),
        (lambda d, rec: d / "nope.pt", [], "does not exist"),
        (lambda d, rec: rec, ["--method", "mappo"], "is a maddpg one"),
        (lambda d, rec: rec, ["--pursuers", "4"], "was trained with n_pursuers=3"),
        (lambda d, rec: rec, ["--checkpoint", "{rec}"], "give one per role"),
    ],
    ids=["json", "empty_folder", "missing", "other_method", "team_size", "two_pursuer_roles"],
)
def test_demo_refuses_what_is_not_a_usable_checkpoint(
    recorded, tmp_path, capsys, make, extra, needle
):
    from eval.demo import main

    (tmp_path / "config.json").write_text(json.dumps(recorded["config"]))
    gif = tmp_path / "videos" / "x.gif"
    path = make(tmp_path, recorded["out"])
    extra = [x.format(rec=recorded["out"]) for x in extra]
    code, _, err = _call(main, ["--checkpoint", str(path), *extra, "--save", str(gif)], capsys)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pursuit-demo: error: "), err
    assert needle in lines[0], lines[0]
    assert not gif.parent.exists()
