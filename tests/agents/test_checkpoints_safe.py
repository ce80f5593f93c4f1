"""Checkpoints load as data only, and every damaged checkpoint fails clearly at load time.

A crafted file whose pickle would run code (``__reduce__`` creating a marker file) is
refused and the marker never appears; missing keys, too few actors, NaN weights, wrong
dtypes, damaged or truncated files and missing paths raise ``CheckpointError`` (a
ValueError) naming the file when the policy is made. A seeded fuzz over damaged copies
of a real small checkpoint: every case loads and acts exactly as the original, or fails
with such an error.
"""

import base64
import copy
import io
import json
import os
import shutil
import struct
import zipfile
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
cloudpickle = pytest.importorskip("cloudpickle")

from agents import make_policy
from agents.checkpoints import CheckpointError, torch_bytes
from agents.learned import LearnedPursuer, read_maddpg
from agents.networks import observation_scale
from agents.sb3_policy import SB3Pursuer
from pursuit_env.files import write_atomic
from training import maddpg, sb3
from training.common import evaluate

ROOT = Path(__file__).resolve().parents[2] / "checkpoints"


class Payload:
    """Unpickling this creates ``marker`` (what a malicious checkpoint would do)."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _small_maddpg(folder):
    """A real (untrained) MADDPG checkpoint, small networks, written by ``maddpg.save``."""
    folder.mkdir(parents=True, exist_ok=True)
    args = maddpg.Args(hidden=8, critic_hidden=8, out=str(folder))
    scale = observation_scale(3, 4, 0.3, 2.0, 10.0)
    torch.manual_seed(0)
    model = maddpg.MADDPG(3, 30, args, scale)
    maddpg.save(folder, model, args, 30, 0, scale)
    return folder / "maddpg.pt"


@pytest.fixture(scope="module")
def small_sb3(tmp_path_factory):
    """A real SB3 checkpoint folder from a very short ``sb3.train`` run."""
    out = tmp_path_factory.mktemp("sb3") / "run"
    args = sb3.SB3Args(
        steps=64, n_envs=1, n_steps=32, batch=32, epochs=1, eval_every=0, hidden=8, max_time=5.0
    )
    args.out = str(out)
    return sb3.train(args, progress=False)


OBS = np.random.default_rng(0).normal(0, 3, (64, 30)).astype(np.float32)


def _maddpg_actions(pol):
    with torch.no_grad():
        return [a(torch.as_tensor(OBS)) for a in pol.actors]


def _sb3_actions(pol):
    with torch.no_grad():
        x = torch.as_tensor(OBS * pol.scale)
        return [pol.model.get_distribution(x).get_actions(deterministic=True)]


def _refused(match_path, fn):
    with pytest.raises(CheckpointError) as e:
        fn()
    assert str(match_path) in str(e.value), str(e.value)
    return str(e.value)


def _rezip(src, dst, replace=None, drop=()):
    """Copy zip ``src`` to ``dst``, replacing members by ``replace`` and leaving out ``drop``."""
    replace = replace or {}
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for name in zin.namelist():
            if name in drop:
                continue
            zout.writestr(name, replace.get(name, zin.read(name)))


def _data_offset(raw, info):
    """Where a zip member's bytes start (after its local header, whose extra field torch pads)."""
    name_len, extra_len = struct.unpack(
        "<HH", raw[info.header_offset + 26 : info.header_offset + 30]
    )
    return info.header_offset + 30 + name_len + extra_len


def _policy_state(folder):
    with zipfile.ZipFile(folder / "sb3.zip") as z:
        return torch.load(io.BytesIO(z.read("policy.pth")), weights_only=True)


# --- code in a checkpoint is never run ------------------------------------------------


def test_maddpg_reduce_payload_is_refused_and_never_runs(tmp_path):
    path = _small_maddpg(tmp_path / "ok")
    ck = torch.load(path, weights_only=True)
    live, marker = tmp_path / "live-marker", tmp_path / "marker"
    proof = tmp_path / "proof.pt"
    torch.save({**ck, "actors": [Payload(live)]}, proof)
    torch.load(proof, weights_only=False)  # the payload is real: plain unpickling runs it
    assert live.exists()
    for where in ("actors", "config", "extra"):
        bad = tmp_path / where / "maddpg.pt"
        bad.parent.mkdir()
        evil = copy.copy(ck)
        if where == "actors":
            evil["actors"] = [Payload(marker), *ck["actors"][1:]]
        elif where == "config":
            evil["config"] = {**ck["config"], "hidden": Payload(marker)}
        else:
            evil["extra"] = Payload(marker)
        torch.save(evil, bad)
        msg = _refused(bad, lambda b=bad: make_policy("maddpg", checkpoint=b.parent))
        assert "refused without running it" in msg
        _refused(bad, lambda b=bad: read_maddpg(b))  # the resume path reads the same way
        assert not marker.exists()


def test_sb3_reduce_payload_is_refused_and_never_runs(tmp_path, small_sb3):
    from stable_baselines3.common.save_util import load_from_zip_file

    marker, live = tmp_path / "marker", tmp_path / "live-marker"
    # a payload in the weights: refused
    bad = tmp_path / "weights"
    shutil.copytree(small_sb3, bad)
    _rezip(small_sb3 / "sb3.zip", bad / "sb3.zip", {"policy.pth": torch_bytes(Payload(marker))})
    msg = _refused(bad / "sb3.zip", lambda: make_policy("sb3", checkpoint=bad))
    assert "refused without running it" in msg
    assert not marker.exists()
    # a payload in SB3's cloudpickled "data" entry: SB3's own loader runs it ...
    data = json.loads(zipfile.ZipFile(small_sb3 / "sb3.zip").read("data"))
    for target, folder in ((live, tmp_path / "live"), (marker, tmp_path / "data")):
        shutil.copytree(small_sb3, folder)
        data["policy_class"] = {
            ":serialized:": base64.b64encode(cloudpickle.dumps(Payload(target)))
        }
        data["policy_class"][":serialized:"] = data["policy_class"][":serialized:"].decode()
        _rezip(small_sb3 / "sb3.zip", folder / "sb3.zip", {"data": json.dumps(data)})
    load_from_zip_file(tmp_path / "live" / "sb3.zip")
    assert live.exists()
    # ... ours never reads that entry: execution and resume both work, nothing runs
    pol = make_policy("sb3", checkpoint=tmp_path / "data")
    ref = SB3Pursuer(small_sb3)
    assert all(torch.equal(a, b) for a, b in zip(_sb3_actions(pol), _sb3_actions(ref), strict=True))
    cfg = json.loads((small_sb3 / "config.json").read_text())
    args = sb3.SB3Args(**{k: cfg[k] for k in sb3.SB3Args.__dataclass_fields__})
    args.out = str(tmp_path / "data")
    sb3.train(args, resume=True, progress=False)  # nothing left to train: loads and saves
    assert not marker.exists()


# --- damaged checkpoints fail at load time, naming the file ---------------------------


def test_maddpg_missing_keys_few_actors_nan_and_dtype(tmp_path):
    path = _small_maddpg(tmp_path / "ok")
    ck = torch.load(path, weights_only=True)

    def variant(name, change):
        p = tmp_path / name / "maddpg.pt"
        p.parent.mkdir()
        c = copy.deepcopy(ck)
        change(c)
        torch.save(c, p)
        return _refused(p, lambda: make_policy("maddpg", checkpoint=p))

    assert "no list of actors" in variant("no-actors", lambda c: c.pop("actors"))
    assert "missing keys ['3.weight']" in variant(
        "no-key", lambda c: c["actors"][1].pop("3.weight")
    )
    assert "config hidden=None" in variant("no-hidden", lambda c: c["config"].pop("hidden"))
    assert "holds 2 actors for n_pursuers=3" in variant("two-actors", lambda c: c["actors"].pop())

    def nan(c):
        c["actors"][2]["3.weight"][0, 1] = float("nan")

    assert "actor 2 3.weight holds NaN" in variant("nan", nan)

    def f64(c):
        c["actors"][0]["1.bias"] = c["actors"][0]["1.bias"].double()

    assert "dtype torch.float64" in variant("f64", f64)
    assert "not a pursuit-maddpg-1" in variant("fmt", lambda c: c.update(format="x"))

    def bad_nets(c):
        c["networks"]["critics"]["net.weights.0"][0, 0, 0] = float("inf")

    p = tmp_path / "nets" / "maddpg.pt"
    p.parent.mkdir()
    c = copy.deepcopy(ck)
    bad_nets(c)
    torch.save(c, p)
    make_policy("maddpg", checkpoint=p)  # execution needs only the actors
    model = maddpg.MADDPG(3, 30, maddpg.Args(hidden=8, critic_hidden=8), c["config"]["obs_scale"])
    msg = _refused(p, lambda: model.load(read_maddpg(p)))  # resuming checks everything
    assert "networks.critics net.weights.0 holds NaN or infinite" in msg


def test_maddpg_damaged_and_truncated_files(tmp_path):
    path = _small_maddpg(tmp_path / "ok")
    raw = path.read_bytes()
    with zipfile.ZipFile(path) as z:  # a byte inside a tensor's data: torch would not notice
        info = next(i for i in z.infolist() if i.filename.endswith("data/0"))
    off = _data_offset(raw, info) + 5
    flipped = tmp_path / "flip.pt"
    flipped.write_bytes(raw[:off] + bytes([raw[off] ^ 0x40]) + raw[off + 1 :])
    assert "fails its CRC check" in _refused(flipped, lambda: LearnedPursuer(flipped))
    cut = tmp_path / "cut.pt"
    cut.write_bytes(raw[: len(raw) // 2])
    assert "not a readable torch file" in _refused(cut, lambda: LearnedPursuer(cut))
    empty = tmp_path / "empty.pt"
    empty.write_bytes(b"")
    _refused(empty, lambda: LearnedPursuer(empty))


def test_sb3_missing_keys_nan_and_damaged_zip(tmp_path, small_sb3):
    state = _policy_state(small_sb3)

    def variant(name, members=None, drop=(), config=None):
        folder = tmp_path / name
        shutil.copytree(small_sb3, folder)
        _rezip(small_sb3 / "sb3.zip", folder / "sb3.zip", members, drop)
        if config is not None:
            cfg = json.loads((small_sb3 / "config.json").read_text())
            config(cfg)
            (folder / "config.json").write_text(json.dumps(cfg))
        return folder

    f = variant("no-pth", drop=("policy.pth",))
    assert "has no policy.pth" in _refused(f / "sb3.zip", lambda: make_policy("sb3", checkpoint=f))
    s = dict(state)
    s.pop("action_net.bias")
    f = variant("no-key", {"policy.pth": torch_bytes(s)})
    msg = _refused(f / "sb3.zip", lambda: make_policy("sb3", checkpoint=f))
    assert "missing keys ['action_net.bias']" in msg
    s = {k: v.clone() for k, v in state.items()}
    s["action_net.weight"][1, 0] = float("nan")
    f = variant("nan", {"policy.pth": torch_bytes(s)})
    msg = _refused(f / "sb3.zip", lambda: make_policy("sb3", checkpoint=f))
    assert "action_net.weight holds NaN" in msg
    f = variant("cfg", config=lambda c: c.pop("obs_scale"))
    _refused(f / "config.json", lambda: make_policy("sb3", checkpoint=f))
    f = variant("hidden", config=lambda c: c.update(hidden=16))
    assert "expected (16," in _refused(f / "sb3.zip", lambda: make_policy("sb3", checkpoint=f))
    raw = (small_sb3 / "sb3.zip").read_bytes()
    f = variant("cut")
    (f / "sb3.zip").write_bytes(raw[: len(raw) - 200])
    msg = _refused(f / "sb3.zip", lambda: make_policy("sb3", checkpoint=f))
    assert "not a readable SB3 model" in msg
    f = variant("flip")
    with zipfile.ZipFile(small_sb3 / "sb3.zip") as z:
        info = z.getinfo("policy.pth")
    off = _data_offset(raw, info) + info.compress_size // 2
    (f / "sb3.zip").write_bytes(raw[:off] + bytes([raw[off] ^ 1]) + raw[off + 1 :])
    _refused(f / "sb3.zip", lambda: make_policy("sb3", checkpoint=f))


def test_nonexistent_paths_are_named(tmp_path):
    for name in ("maddpg", "sb3"):
        with pytest.raises(CheckpointError, match=r"checkpoint nope does not exist"):
            make_policy(name, checkpoint="nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(CheckpointError, match=r"checkpoint .*empty.maddpg\.pt does not exist"):
        make_policy("maddpg", checkpoint=tmp_path / "empty")
    with pytest.raises(CheckpointError, match=r"checkpoint .*empty.sb3\.zip does not exist"):
        make_policy("sb3", checkpoint=tmp_path / "empty")
    assert issubclass(CheckpointError, ValueError)


# --- writing is atomic ----------------------------------------------------------------


def test_writes_are_atomic(tmp_path, monkeypatch):
    target = tmp_path / "maddpg.pt"
    target.write_bytes(b"old")

    def fail(*_):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError, match="disk full"):
        write_atomic(target, b"new contents")
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["maddpg.pt"]  # no temporary left
    monkeypatch.undo()
    write_atomic(target, b"new contents")
    assert target.read_bytes() == b"new contents"
    path = _small_maddpg(tmp_path / "run")
    assert sorted(p.name for p in path.parent.iterdir()) == ["config.json", "maddpg.pt"]


# --- seeded fuzz over damage ----------------------------------------------------------


def _maddpg_case(rng, raw, ck, marker):
    """One damaged copy of the checkpoint (bytes) and what was done to it."""
    kind = str(
        rng.choice(["flip", "truncate", "delete", "dtype", "value", "shape", "foreign", "retype"])
    )
    if kind == "flip":
        b = bytearray(raw)
        for pos in rng.integers(0, len(b), int(rng.integers(1, 5))):
            b[pos] ^= int(rng.integers(1, 256))
        return kind, bytes(b)
    if kind == "truncate":
        return kind, raw[: int(rng.integers(0, len(raw)))]
    c = copy.deepcopy(ck)
    actor = c["actors"][int(rng.integers(0, 3))]
    key = str(rng.choice(sorted(actor)))
    if kind == "delete":
        where = str(rng.choice(["top", "config", "actor", "networks"]))
        d = {"top": c, "config": c["config"], "actor": actor, "networks": c["networks"]}[where]
        d.pop(str(rng.choice(sorted(d))))
    elif kind == "dtype":
        dt = [torch.float64, torch.float16, torch.bfloat16, torch.int32, torch.int64]
        actor[key] = actor[key].to(dt[int(rng.integers(0, len(dt)))])
    elif kind == "value":
        t = actor[key].reshape(-1)
        t[int(rng.integers(0, t.numel()))] = float(rng.choice([np.nan, np.inf, -np.inf]))
    elif kind == "shape":
        actor[key] = actor[key][1:] if actor[key].shape[0] > 1 else actor[key][:0]
    elif kind == "foreign":
        where = str(rng.choice(["actor", "config", "top"]))
        {"actor": actor, "config": c["config"], "top": c}[where][key] = Payload(marker)
    else:  # retype: a config size becomes something else
        field = str(rng.choice(["obs_dim", "n_pursuers", "hidden", "obs_scale", "features"]))
        values = ["30", -1, 10**9, [1.0] * 3, 2.5, True, None]
        c["config"][field] = values[int(rng.integers(0, len(values)))]
    return kind, torch_bytes(c)


def test_fuzzed_maddpg_checkpoints_load_same_or_fail_clearly(tmp_path):
    path = _small_maddpg(tmp_path / "ok")
    raw, ck = path.read_bytes(), torch.load(path, weights_only=True)
    ref = _maddpg_actions(LearnedPursuer(path))
    marker = tmp_path / "marker"
    rng = np.random.default_rng(2026)
    counts = {"loaded-same": 0, "clear-error": 0}
    kinds: dict[str, int] = {}
    for i in range(160):
        kind, data = _maddpg_case(rng, raw, ck, marker)
        kinds[kind] = kinds.get(kind, 0) + 1
        p = tmp_path / f"case{i}.pt"
        p.write_bytes(data)
        try:
            pol = LearnedPursuer(p)
        except CheckpointError as exc:
            assert str(p) in str(exc), (i, kind, str(exc))
            counts["clear-error"] += 1
            continue
        acts = _maddpg_actions(pol)
        assert all(torch.equal(a, b) for a, b in zip(acts, ref, strict=True)), (i, kind)
        counts["loaded-same"] += 1
        try:  # what loads for execution also resumes, or fails clearly
            resumed = read_maddpg(p)
            scale = ck["config"]["obs_scale"]
            model = maddpg.MADDPG(3, 30, maddpg.Args(hidden=8, critic_hidden=8), scale)
            model.load(resumed)
        except CheckpointError as exc:
            assert str(p) in str(exc), (i, kind, str(exc))
    assert not marker.exists()
    report = f"maddpg fuzz over {sum(kinds.values())} cases {kinds}: {counts}"
    print(report)
    assert sum(counts.values()) == 160 and min(counts.values()) > 0, report


def test_fuzzed_sb3_checkpoints_load_same_or_fail_clearly(tmp_path, small_sb3):
    raw = (small_sb3 / "sb3.zip").read_bytes()
    state = _policy_state(small_sb3)
    ref = _sb3_actions(SB3Pursuer(small_sb3))
    rng = np.random.default_rng(7)
    counts = {"loaded-same": 0, "clear-error": 0}
    for i in range(60):
        folder = tmp_path / f"case{i}"
        folder.mkdir()
        shutil.copy(small_sb3 / "config.json", folder / "config.json")
        kind = str(rng.choice(["flip", "truncate", "delete", "dtype"]))
        if kind == "flip":
            b = bytearray(raw)
            for pos in rng.integers(0, len(b), int(rng.integers(1, 4))):
                b[pos] ^= int(rng.integers(1, 256))
            (folder / "sb3.zip").write_bytes(bytes(b))
        elif kind == "truncate":
            (folder / "sb3.zip").write_bytes(raw[: int(rng.integers(0, len(raw)))])
        else:
            s = dict(state)
            key = str(rng.choice(sorted(s)))
            if kind == "delete":
                s.pop(key)
            else:
                s[key] = s[key].to(torch.float64)
            _rezip(small_sb3 / "sb3.zip", folder / "sb3.zip", {"policy.pth": torch_bytes(s)})
        try:
            pol = SB3Pursuer(folder)
        except CheckpointError as exc:
            assert str(folder / "sb3.zip") in str(exc), (i, kind, str(exc))
            counts["clear-error"] += 1
            continue
        assert all(torch.equal(a, b) for a, b in zip(_sb3_actions(pol), ref, strict=True)), (
            i,
            kind,
        )
        counts["loaded-same"] += 1
    report = f"sb3 fuzz over 60 cases: {counts}"
    print(report)
    assert sum(counts.values()) == 60 and counts["clear-error"] > 0, report


# --- the shipped checkpoints ----------------------------------------------------------


def _shipped(method, name):
    folder = ROOT / method / name
    if not folder.is_dir():
        pytest.skip(f"no shipped checkpoint {folder}")
    return folder


def _curve_check(name):
    """The shipped MADDPG checkpoint, read as data only, repeats its own recorded evaluation.

    ``curve.csv``'s last row is the training-time evaluation (20 episodes from seed 10000)
    of the state saved in ``maddpg.pt``; the actors executed by ``make_policy`` are
    exactly the ones exported from it, and evaluating it twice gives the same numbers.
    The recorded row itself is matched exactly only on a machine whose float results are
    the training machine's: torch's CPU kernels for the training model's stacked actors
    differ between processors and builds in the last bits, and a closed-loop episode turns
    a last-bit difference into another trajectory. On an AMD EPYC (AVX-512) the three 600k-step checkpoints
    gave GP 8/20 captured, t_c 58.53 s (recorded 8/20, 58.44 s), MCP 11/20, 57.08 s
    (10/20, 51.70 s) and PFP 10/20, 39.65 s (10/20, 39.62 s). So across machines: the
    captured count within two episodes of the record, and with the same count the mean
    capture time within 1 %.
    """
    folder = _shipped("maddpg", name)
    ck = read_maddpg(folder)
    cfg = ck["config"]
    fields = set(maddpg.Args.__dataclass_fields__) - {"obs_scale"}
    args = maddpg.Args(
        **{k: v for k, v in cfg.items() if k in fields}, obs_scale=cfg["obs_scale"] is not None
    )
    model = maddpg.MADDPG(cfg["n_pursuers"], cfg["obs_dim"], args, cfg["obs_scale"])
    model.load(ck)
    for i, exported in enumerate(ck["actors"]):
        mine = model.actors.export(i)
        assert all(torch.equal(mine[k], exported[k]) for k in exported), (name, i)
    last = (folder / "curve.csv").read_text().strip().splitlines()[-1].split(",")
    assert int(last[0]) == ck["step"]
    episodes = cfg["eval_episodes"]
    ev = evaluate(model.act, args, episodes, seed=10_000)
    assert evaluate(model.act, args, episodes, seed=10_000) == ev, name  # repeatable
    got, want = round(ev["success_rate"] * episodes), round(float(last[1]) * episodes)
    assert abs(got - want) <= 2, (name, ev, last)
    if got == want and got > 0:
        assert ev["capture_time"] == pytest.approx(float(last[2]), rel=0.01), (name, ev, last)


def test_shipped_checkpoints_load_as_data():
    for method, cls in (("maddpg", LearnedPursuer), ("sb3", SB3Pursuer)):
        for folder in sorted((ROOT / method).glob("table1-*")):
            pol = cls(folder)
            assert np.isfinite(torch.cat([a.reshape(-1) for a in _acts(pol)]).numpy()).all()
    _curve_check("table1-random")


def _acts(pol):
    return _maddpg_actions(pol) if isinstance(pol, LearnedPursuer) else _sb3_actions(pol)


@pytest.mark.full
@pytest.mark.parametrize("name", ["table1-gp", "table1-mcp", "table1-pfp"])
def test_shipped_maddpg_checkpoints_repeat_their_curves(name):
    _curve_check(name)


def test_deeply_nested_data_is_a_clear_error(tmp_path):
    buf = io.BytesIO()
    torch.save([], buf)
    deep = tmp_path / "deep.pt"
    with zipfile.ZipFile(io.BytesIO(buf.getvalue())) as z, zipfile.ZipFile(deep, "w") as w:
        for name in z.namelist():  # data.pkl: 100000 lists, each appended to the one before
            nested = b"\x80\x02" + b"]" * 100_000 + b"a" * 99_999 + b"."
            w.writestr(name, nested if name.endswith("data.pkl") else z.read(name))
    assert "nested too deeply" in _refused(deep, lambda: LearnedPursuer(deep))


def test_written_files_get_a_plain_open_s_mode(tmp_path):
    """Not the temporary's private 0o600: results and shipped files are readable."""
    old = os.umask(0o022)
    try:
        write_atomic(tmp_path / "a.csv", "x")
        os.umask(0o077)
        write_atomic(tmp_path / "b.csv", "x")
    finally:
        os.umask(old)
    assert (tmp_path / "a.csv").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "b.csv").stat().st_mode & 0o777 == 0o600
