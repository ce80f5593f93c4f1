"""Shipped actor files (agents/shipped): weights only, the training checkpoints' actions bit
for bit, refused clearly when foreign or damaged, resolved after PURSUIT_CHECKPOINTS and the
repository's checkpoints/, and installed by the wheel."""

from __future__ import annotations

import csv
import hashlib
import importlib
import io
import os
import re
import shutil
import struct
import subprocess
import sys
import sysconfig
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

import pursuit_env
from agents import POLICIES, make_policy, shipped
from agents.checkpoints import ACTOR_FORMAT, CheckpointError, read_actor_file, torch_bytes
from agents.learned import LearnedPursuer, read_maddpg
from agents.mappo_policy import MAPPOPursuer
from agents.sb3_policy import SB3Pursuer
from agents.shield import ShieldedPolicy
from agents.shipped import export as exporter
from eval.grid import EVADERS, Grid, available, checkpoint_for, run_trial

ROOT = Path(__file__).resolve().parents[2]
CLASSES = {"maddpg": LearnedPursuer, "sb3": SB3Pursuer, "mappo": MAPPOPursuer}
TRAINING = {"maddpg": "maddpg.pt", "sb3": "sb3.zip", "mappo": "mappo.pt"}
CASES = [(m, e) for m in CLASSES for e in EVADERS]


def _training(method, evader):
    folder = ROOT / "checkpoints" / method / f"table1-{evader}"
    if not folder.is_dir():
        pytest.skip(f"no training checkpoint {folder} in this checkout")
    return folder


def _refused(path, fn, match=""):
    with pytest.raises(CheckpointError) as e:
        fn()
    assert str(path) in str(e.value), str(e.value)
    assert match in str(e.value), str(e.value)
    return str(e.value)


@pytest.fixture
def no_repo(monkeypatch):
    """Resolve as an installed package does: no PURSUIT_CHECKPOINTS, no checkpoints/."""
    monkeypatch.delenv("PURSUIT_CHECKPOINTS", raising=False)
    monkeypatch.setattr(shipped, "REPO_CHECKPOINTS", ROOT / "no-checkpoints-here")


# --- the split of agents/learned.py --------------------------------------------------


def test_every_entry_point_in_pyproject_and_the_installed_metadata_resolves():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    declared = project["project"]["entry-points"]["pursuit_env.policies"]
    assert declared["sb3"] == "agents.sb3_policy:SB3Pursuer"
    assert declared["maddpg"] == "agents.learned:LearnedPursuer"
    for target in {*declared.values(), *POLICIES.values()}:
        module, attr = target.split(":")
        assert callable(getattr(importlib.import_module(module), attr)), target
    assert POLICIES["sb3"] == declared["sb3"], "reinstall: pip install -e ."
    assert importlib.import_module(declared["sb3"].split(":")[0]).SB3Pursuer is SB3Pursuer


# --- the files -----------------------------------------------------------------------


@pytest.mark.parametrize(("method", "evader"), CASES)
def test_shipped_file_is_weights_only_small_and_from_the_committed_checkpoint(method, evader):
    path = shipped.shipped_file(method, evader)
    assert path.is_file(), path
    assert 10_000 < path.stat().st_size < 100_000, (path, path.stat().st_size)
    ck = read_actor_file(path, method)
    assert set(ck) == {"format", "method", "evader", "config", "actors", "source", "path"}
    assert (ck["format"], ck["method"], ck["evader"]) == (ACTOR_FORMAT, method, evader)
    assert set(ck["config"]) <= set(exporter.LOADER_KEYS)
    assert len(ck["actors"]) == (ck["config"]["n_pursuers"] if method == "maddpg" else 1)
    keys = {k for a in ck["actors"] for k in a}
    assert not any(w in k for k in keys for w in ("critic", "value", "log_std", "optim")), keys
    src = ck["source"]
    assert src["config"]["evader"] == evader and src["command"].startswith("pursuit-train")
    file = _training(method, evader) / TRAINING[method]
    # a re-trained checkpoint without a re-export fails here
    assert src["sha256"] == hashlib.sha256(file.read_bytes()).hexdigest(), "re-export it"


def _views_and_actions(method, evader, steps=100):
    """(full, shipped) actions of every pursuer on a seeded rollout run by the full policy."""
    folder = _training(method, evader)
    full = CLASSES[method](folder)
    ship = CLASSES[method](shipped.shipped_file(method, evader))
    if method == "sb3":  # plain torch modules against SB3's own policy
        assert ship.shipped and not full.shipped
    env = pursuit_env.parallel_env(scenario="two_obstacles", max_time=60.0)
    ev = make_policy(evader)
    ev.reset(seed=3)
    env.reset(seed=3)
    pairs = []
    for _ in range(steps):
        if not env.agents:
            break
        actions = {}
        for a in env.agents:
            if a == "evader_0":
                actions[a] = ev.act(env.view(a))
                continue
            u, v = full.act(env.view(a)), ship.act(env.view(a))
            pairs.append((u, v))
            actions[a] = u
        env.step(actions)
    return pairs


@pytest.mark.parametrize("method", CLASSES)
def test_shipped_actor_gives_the_training_checkpoints_actions_bit_for_bit(method):
    n = 0
    for evader in EVADERS:
        pairs = _views_and_actions(method, evader)
        for u, v in pairs:
            assert u.dtype == v.dtype == np.float32 and u.tobytes() == v.tobytes(), (u, v)
        n += len(pairs)
        assert len({u.tobytes() for u, _ in pairs}) > len(pairs) // 2  # the actions do vary
    assert n >= 4 * 3 * 40, n  # every evader's episode runs at least 40 steps


def test_shipped_sb3_runs_without_stable_baselines3(monkeypatch, no_repo):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # import fails
    with pytest.raises(ImportError):
        import stable_baselines3  # noqa: F401
    assert available("sb3", "gp") and available("sb3-shield", "pfp")
    pol = make_policy("sb3")
    env = pursuit_env.parallel_env(scenario="two_obstacles")
    env.reset(seed=0)
    a = pol.act(env.view("pursuer_0"))
    assert a.shape == (2,) and np.all(np.abs(a) <= 1.0)
    monkeypatch.setattr(shipped, "REPO_CHECKPOINTS", ROOT / "checkpoints")
    if (ROOT / "checkpoints" / "sb3").is_dir():  # a training zip needs stable-baselines3
        assert not available("sb3", "gp")


# --- the exporter --------------------------------------------------------------------


@pytest.mark.parametrize("method", CLASSES)
def test_export_rewrites_the_committed_file(tmp_path, method):
    folder = _training(method, "gp")
    out = tmp_path / "sub" / "table1-gp.pt"
    assert exporter.main(["--from", str(folder), "--out", str(out)]) == 0
    mine, ref = (
        read_actor_file(out, method),
        read_actor_file(shipped.shipped_file(method, "gp"), method),
    )
    for k in ("format", "method", "evader", "config", "source"):
        assert mine[k] == ref[k], k
    assert len(mine["actors"]) == len(ref["actors"])
    for a, b in zip(mine["actors"], ref["actors"], strict=True):
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    assert not [p for p in out.parent.iterdir() if p != out]  # no temporary left behind


def test_export_refuses_what_is_not_a_training_folder(tmp_path, capsys):
    _refused(tmp_path, lambda: exporter.export(tmp_path, tmp_path / "x.pt"), "not a training")
    assert not (tmp_path / "x.pt").exists()
    for argv in ([], ["--all", "--from", "x"], ["--from", "x"]):
        with pytest.raises(SystemExit):
            exporter.main(argv)
    # a damaged training file: refused by its reader, nothing written
    folder = tmp_path / "bad"
    folder.mkdir()
    (folder / "maddpg.pt").write_bytes(b"not a torch file")
    _refused(folder / "maddpg.pt", lambda: exporter.export(folder, tmp_path / "y.pt"))
    assert not (tmp_path / "y.pt").exists()


# --- foreign and damaged files -------------------------------------------------------


def _payload(method="maddpg", evader="gp"):
    return read_actor_file(shipped.shipped_file(method, evader), method)


def _write(path, obj):
    obj = {k: v for k, v in obj.items() if k != "path"}
    path.write_bytes(torch_bytes(obj))
    return path


def test_foreign_damaged_and_mismatched_actor_files_are_refused_naming_the_file(tmp_path):
    m_file, s_file = shipped.shipped_file("maddpg", "gp"), shipped.shipped_file("sb3", "gp")
    _refused(s_file, lambda: LearnedPursuer(s_file), "holds a 'sb3' actor, not a 'maddpg' one")
    _refused(m_file, lambda: SB3Pursuer(m_file), "holds a 'maddpg' actor, not a 'sb3' one")
    _refused(m_file, lambda: read_maddpg(m_file), "is not a pursuit-maddpg-1 checkpoint")
    train = _training("maddpg", "gp") / "maddpg.pt"
    foreign = tmp_path / "foreign.pt"
    shutil.copy(train, foreign)
    _refused(foreign, lambda: SB3Pursuer(foreign), "is not a pursuit-actor-1 actor file")
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"\x00" * 100)
    for cls in CLASSES.values():
        _refused(junk, lambda c=cls: c(junk), "not a readable torch file")
    raw = m_file.read_bytes()
    with zipfile.ZipFile(io.BytesIO(raw)) as z:
        info = next(i for i in z.infolist() if i.filename.endswith("/data/0"))
    name_len, extra_len = struct.unpack(
        "<HH", raw[info.header_offset + 26 : info.header_offset + 30]
    )
    flipped = bytearray(raw)  # one bit of a weight, inside the member's stored bytes
    flipped[info.header_offset + 30 + name_len + extra_len + info.compress_size // 2] ^= 0x10
    bad = tmp_path / "flipped.pt"
    bad.write_bytes(bytes(flipped))
    _refused(bad, lambda: LearnedPursuer(bad), "damaged")
    cut = tmp_path / "cut.pt"
    cut.write_bytes(raw[: len(raw) // 2])
    _refused(cut, lambda: LearnedPursuer(cut))
    _refused(tmp_path / "none.pt", lambda: SB3Pursuer(tmp_path / "none.pt"), "does not exist")


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda c: c["actors"].pop(), "holds 2 actors for n_pursuers=3"),
        (lambda c: c["actors"][1].pop("3.weight"), "actor 1 does not fit"),
        (lambda c: c["actors"][0]["1.bias"].fill_(float("nan")), "NaN"),
        (lambda c: c["config"].update(obs_dim=31), "does not fit n_pursuers"),
        (lambda c: c["config"].update(hidden=10**6), "hidden"),
        (lambda c: c["config"].update(features=[3]), "features"),
        (lambda c: c.pop("evader"), "names no evader"),
        (lambda c: c.pop("source"), "no source"),
        (lambda c: c.update(actors=[]), "no list of actors"),
        (lambda c: c.update(format="pursuit-actor-9"), "nor a pursuit-actor-1 actor file"),
    ],
)
def test_a_wrong_maddpg_actor_file_is_a_clear_error(tmp_path, change, match):
    ck = _payload()
    change(ck)
    path = _write(tmp_path / "changed.pt", ck)
    _refused(path, lambda: LearnedPursuer(path), match)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda c: c["actors"].append(c["actors"][0]), "holds 2 actors, not 1"),
        (lambda c: c["actors"][0].pop("4.bias"), "actor 0 does not fit"),
        (lambda c: c["config"].pop("obs_scale"), "obs_scale is missing"),
        (lambda c: c.update(method="mappo"), "holds a 'mappo' actor"),
    ],
)
def test_a_wrong_sb3_actor_file_is_a_clear_error(tmp_path, change, match):
    ck = _payload("sb3")
    change(ck)
    path = _write(tmp_path / "changed.pt", ck)
    _refused(path, lambda: SB3Pursuer(path), match)


# --- resolution ----------------------------------------------------------------------


def test_outside_a_clone_the_shipped_actors_are_found(no_repo, tmp_path):
    assert shipped.checkpoint_source() == ("shipped", shipped.SHIPPED)
    for method in CLASSES:
        for m in (method, f"{method}-shield"):
            assert available(m) and all(available(m, e) for e in EVADERS)
            assert checkpoint_for(m, "mcp") == shipped.shipped_file(method, "mcp")
    assert checkpoint_for("becbvc", "gp") is None
    pol = make_policy("maddpg")
    assert Path(pol.path) == shipped.shipped_file("maddpg", shipped.DEFAULT_EVADER)
    assert Path(make_policy("sb3", evader="pfp").path) == shipped.shipped_file("sb3", "pfp")
    shielded = make_policy("maddpg", shield=True, evader="random")
    assert isinstance(shielded, ShieldedPolicy)
    assert Path(shielded.inner.path) == shipped.shipped_file("maddpg", "random")
    with pytest.raises(ValueError, match=r"evader 'nobody'.*\['gp', 'mcp', 'pfp', 'random'\]"):
        make_policy("maddpg", evader="nobody")
    with pytest.raises(TypeError, match="evader"):
        make_policy("sb3", evader=3)
    for cls in CLASSES.values():  # the classes themselves never guess a checkpoint
        with pytest.raises(ValueError, match="checkpoint=PATH"):
            cls()
    with pytest.raises(ValueError, match="not both"):
        make_policy("maddpg", checkpoint=str(shipped.shipped_file("maddpg", "gp")), evader="gp")
    spec = Grid(
        methods=["maddpg-shield"],
        evaders=["pfp"],
        scenarios=["two_obstacles"],
        trials=1,
        env={"max_time": 3.0},
    )
    row = run_trial(spec.specs()[0])  # a trial of the grid runs on the shipped actor
    assert row["method"] == "maddpg-shield" and row["steps"] > 0


def test_the_repository_checkpoints_come_before_the_shipped_ones(monkeypatch):
    monkeypatch.delenv("PURSUIT_CHECKPOINTS", raising=False)
    folder = _training("maddpg", "gp")
    assert shipped.checkpoint_source() == ("repo", ROOT / "checkpoints")
    assert checkpoint_for("maddpg", "gp") == folder / "maddpg.pt"
    assert checkpoint_for("sb3-shield", "gp") == _training("sb3", "gp") / "sb3.zip"
    assert Path(make_policy("maddpg").path) == folder / "maddpg.pt"


def test_pursuit_checkpoints_comes_first_and_alone(monkeypatch, tmp_path):
    (tmp_path / "maddpg").mkdir()
    shutil.copytree(_training("maddpg", "mcp"), tmp_path / "maddpg" / "table1-mcp")
    monkeypatch.setenv("PURSUIT_CHECKPOINTS", str(tmp_path))
    assert checkpoint_for("maddpg", "mcp") == tmp_path / "maddpg" / "table1-mcp" / "maddpg.pt"
    assert checkpoint_for("maddpg", "gp") is None and not available("maddpg", "gp")
    assert not available("sb3") and available("maddpg")
    assert Path(make_policy("maddpg", evader="mcp").path).is_relative_to(tmp_path)
    with pytest.raises(ValueError, match=rf"PURSUIT_CHECKPOINTS={re.escape(str(tmp_path))}.*'mcp'"):
        make_policy("maddpg")


# --- the wheel -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    """A wheel built offline from a copy of this checkout's package sources."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    ignore = shutil.ignore_patterns("__pycache__", "*.so", "*.egg-info", ".*")
    for pkg in ("pursuit_env", "agents", "training", "eval"):
        shutil.copytree(ROOT / pkg, src / pkg, ignore=ignore)
    for f in ("pyproject.toml", "setup.py", "README.md"):
        shutil.copy(ROOT / f, src / f)
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation"]
    cmd += ["--no-index", "-q", "-w", str(tmp / "dist"), str(src)]
    subprocess.run(cmd, check=True, cwd=tmp, capture_output=True, timeout=300)
    (whl,) = (tmp / "dist").glob("*.whl")
    return whl


def test_the_wheel_holds_the_shipped_actors(wheel):
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        for method, evader in CASES:
            name = f"agents/shipped/{method}/table1-{evader}.pt"
            assert name in names, sorted(n for n in names if "shipped" in n)
            assert z.read(name) == shipped.shipped_file(method, evader).read_bytes()
        assert "agents/shipped/export.py" in names
        (ep,) = [n for n in names if n.endswith(".dist-info/entry_points.txt")]
        assert "sb3 = agents.sb3_policy:SB3Pursuer" in z.read(ep).decode()
    assert not any(n.startswith("checkpoints/") for n in names)  # training folders stay out


def _rows(path):
    with Path(path).open(newline="") as f:
        return [{k: v for k, v in r.items() if k != "wall_time"} for r in csv.DictReader(f)]


def test_the_installed_wheel_runs_the_learned_methods_from_another_folder(
    wheel, tmp_path, monkeypatch
):
    monkeypatch.delenv("PURSUIT_CHECKPOINTS", raising=False)
    site = tmp_path / "site"
    with zipfile.ZipFile(wheel) as z:
        z.extractall(site)
    cwd = tmp_path / "elsewhere"
    cwd.mkdir()
    grid = ["--scenario", "two_obstacles", "--methods", "maddpg,sb3,maddpg-shield"]
    grid += ["--evaders", "gp", "--trials", "2", "--max-time", "20", "--workers", "1"]
    grid += ["--no-figures", "--quiet"]
    script = (
        "import sys, agents, eval.grid as g\n"
        "assert agents.__file__.startswith(sys.argv[1]), agents.__file__\n"
        "assert g.available('maddpg', 'gp') and g.available('sb3-shield', 'pfp')\n"
        "print(g.checkpoint_for('maddpg', 'gp'))\n"
        "from eval.cli import main\n"
        "main(sys.argv[2:])\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("PURSUIT_CHECKPOINTS", "PYTHONPATH")}
    env["PYTHONPATH"] = os.pathsep.join([str(site), sysconfig.get_paths()["purelib"]])
    # -S: no .pth files, so the editable install of this checkout is not on the path
    cmd = [sys.executable, "-S", "-c", script, str(site), *grid, "--out", str(cwd / "res")]
    out = subprocess.run(
        cmd, check=False, cwd=cwd, env=env, capture_output=True, text=True, timeout=600
    )
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.splitlines()[0] == str(site / "agents/shipped/maddpg/table1-gp.pt")
    installed = _rows(cwd / "res" / "trials.csv")
    assert len(installed) == 6
    # the same grid here, on the training checkpoints: the same trials, field for field
    from eval.cli import main

    if not (ROOT / "checkpoints" / "sb3" / "table1-gp").is_dir():
        pytest.skip("no training checkpoints to compare with")
    main([*grid, "--out", str(tmp_path / "clone")])
    assert installed == _rows(tmp_path / "clone" / "trials.csv")
