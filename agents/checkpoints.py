"""Reading checkpoints as data only: the rules every learned policy shares.

A checkpoint file is decoded by ``read_tensor_data`` (zip CRCs, ``torch.load(weights_only=
True)``, a plain-data walk) and its contents are checked against the networks they must
fill (``check_state_dict``, ``check_finite``, ``config_int``, ``config_scale``,
``check_layout``, ``config_features``) before a policy is made; the first ``act`` checks the
view against the config (``checked_observation``). Every failure is a ``CheckpointError``
naming the file. See docs/checkpoints.md.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from pursuit_env import AgentView, encode
from pursuit_env.view import obs_size, obstacle_slots


def checked_observation(view: AgentView, path: str, config: dict[str, Any]) -> np.ndarray:
    """``encode(view)``, after checking the view against a checkpoint's config.

    Raises ValueError naming ``path`` when the team size, the number of evaders or the
    observation size differs.
    """
    n = int(config["n_pursuers"])
    if view.n_pursuers != n:
        raise ValueError(
            f"checkpoint {path} was trained with n_pursuers={n}, the env has {view.n_pursuers}"
        )
    m = int(config.get("n_evaders", 1))
    if view.n_evaders > m:
        raise ValueError(
            f"checkpoint {path} was trained with n_evaders={m}, the view holds "
            f"{view.n_evaders} evaders: learned pursuers take one evader"
        )
    obs = encode(view)
    if obs.shape[0] != int(config["obs_dim"]):
        raise ValueError(
            f"checkpoint {path} expects observations of size {config['obs_dim']}, "
            f"the env gives {obs.shape[0]}"
        )
    return obs


class CheckpointError(ValueError):
    """A checkpoint that cannot be used: missing, damaged, foreign or mismatched.

    The message names the file and what is wrong. A ValueError, so callers that catch
    ValueError for bad input catch it too.
    """


MAX_SIZE = 4096
"""Upper bound on ``obs_dim``, ``hidden`` and ``n_pursuers`` read from a checkpoint (a
damaged size must not allocate gigabytes before the weights are compared with it)."""


def torch_bytes(obj: Any) -> bytes:
    """``torch.save(obj)`` into memory (for ``write_atomic``)."""
    import io

    import torch

    buf = io.BytesIO()
    torch.save(obj, buf)
    return buf.getvalue()


_PLAIN = (str, int, float, bool, type(None))


def check_plain(obj: Any, path: str | Path, where: str = "") -> None:
    """Raise CheckpointError unless ``obj`` is tensors in dicts, lists, tuples and scalars.

    ``torch.load(weights_only=True)`` already refuses every class outside its small
    allow-list; this also refuses the allowed non-data ones (dtypes, devices, sizes) and
    tensors that are not dense CPU tensors.
    """
    import torch

    if isinstance(obj, _PLAIN):
        return
    if isinstance(obj, torch.Tensor):
        if obj.layout != torch.strided or obj.device.type != "cpu" or obj.is_quantized:
            raise CheckpointError(f"checkpoint {path}: {where or 'a tensor'} is not a dense tensor")
        return
    if isinstance(obj, dict):
        for k, v in obj.items():
            if not isinstance(k, (str, int)):
                raise CheckpointError(f"checkpoint {path}: {where or 'a dict'} has a key {k!r}")
            check_plain(v, path, f"{where}.{k}" if where else str(k))
        return
    if isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            check_plain(v, path, f"{where}[{i}]")
        return
    raise CheckpointError(
        f"checkpoint {path}: {where or 'the file'} holds a {type(obj).__name__}, not plain data"
    )


def read_tensor_data(data: bytes, path: str | Path) -> Any:
    """Decode ``torch.save`` bytes as data only; every failure is a CheckpointError naming ``path``.

    First every member of the torch file (a zip archive) is read and its CRC-32 checked
    (torch itself does not check them, so a flipped byte in a weight would load
    silently); then ``torch.load(weights_only=True)``, which builds only tensors and
    plain containers and refuses any other class without running it; then
    ``check_plain``.
    """
    import io
    import pickle

    import torch

    try:
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            bad = z.testzip()
    except Exception as exc:  # any damage to the archive structure
        raise CheckpointError(
            f"checkpoint {path} is not a readable torch file (damaged or not a zip archive: "
            f"{type(exc).__name__}: {exc})"
        ) from exc
    if bad is not None:
        raise CheckpointError(
            f"checkpoint {path} is not a readable torch file: {bad} fails its CRC check (damaged)"
        )
    try:
        obj = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        first = str(exc).strip().splitlines()
        raise CheckpointError(
            f"checkpoint {path} holds something other than tensors and plain data; refused "
            f"without running it ({first[0] if first else 'unpickling error'})"
        ) from exc
    except Exception as exc:  # torch's reader on a file that passed the zip checks
        raise CheckpointError(
            f"checkpoint {path} is not a readable torch file: {type(exc).__name__}: {exc}"
        ) from exc
    try:
        check_plain(obj, path)
    except RecursionError:
        raise CheckpointError(
            f"checkpoint {path} is nested too deeply to be a checkpoint"
        ) from None
    return obj


def check_state_dict(state: Any, expected: dict[str, Any], path: str | Path, what: str) -> None:
    """Compare a loaded state dict with a module's: keys, shapes, float32, finite values.

    ``expected`` maps key -> tensor (a freshly built module's ``state_dict()``). Raises
    CheckpointError naming ``path`` and ``what`` (e.g. "actor 1") and the first mismatch.
    """
    import torch

    if not isinstance(state, dict):
        raise CheckpointError(f"checkpoint {path}: {what} is a {type(state).__name__}, not a dict")
    missing = sorted(set(expected) - set(state))
    extra = sorted(set(state) - set(expected))
    if missing or extra:
        raise CheckpointError(
            f"checkpoint {path}: {what} does not fit the network: missing keys {missing}, "
            f"unexpected keys {extra}"
        )
    for k, ref in expected.items():
        t = state[k]
        if not isinstance(t, torch.Tensor):
            raise CheckpointError(f"checkpoint {path}: {what} {k} is not a tensor")
        if t.dtype != ref.dtype:
            raise CheckpointError(
                f"checkpoint {path}: {what} {k} has dtype {t.dtype}, expected {ref.dtype}"
            )
        if tuple(t.shape) != tuple(ref.shape):
            raise CheckpointError(
                f"checkpoint {path}: {what} {k} has shape {tuple(t.shape)}, "
                f"expected {tuple(ref.shape)}"
            )
        if t.is_floating_point() and not bool(torch.isfinite(t).all()):
            raise CheckpointError(f"checkpoint {path}: {what} {k} holds NaN or infinite values")


def check_finite(obj: Any, path: str | Path, what: str) -> None:
    """Raise CheckpointError if any floating tensor inside ``obj`` holds NaN or inf."""
    import torch

    if isinstance(obj, torch.Tensor):
        if obj.is_floating_point() and not bool(torch.isfinite(obj).all()):
            raise CheckpointError(f"checkpoint {path}: {what} holds NaN or infinite values")
    elif isinstance(obj, dict):
        for k, v in obj.items():
            check_finite(v, path, f"{what}.{k}")
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            check_finite(v, path, f"{what}[{i}]")


def config_int(config: dict[str, Any], key: str, path: str | Path, low: int = 1) -> int:
    """``config[key]`` as an int in ``[low, MAX_SIZE]``, else CheckpointError naming it."""
    v = config.get(key)
    if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= MAX_SIZE:
        raise CheckpointError(
            f"checkpoint {path}: config {key}={v!r} is not an integer in [{low}, {MAX_SIZE}]"
        )
    return v


def config_scale(config: dict[str, Any], path: str | Path, obs_dim: int) -> list[float] | None:
    """``config["obs_scale"]``: None or ``obs_dim`` finite numbers, else CheckpointError."""
    s = config.get("obs_scale")
    if s is None:
        return None
    ok = isinstance(s, list) and len(s) == obs_dim
    ok = ok and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in s)
    if not ok or not np.all(np.isfinite(np.asarray(s, np.float64))):
        raise CheckpointError(
            f"checkpoint {path}: config obs_scale is not a list of {obs_dim} finite numbers"
        )
    return [float(x) for x in s]


def check_layout(config: dict[str, Any], path: str | Path) -> tuple[int, int]:
    """``(obs_dim, n_pursuers)`` after checking that they fit ``pursuit_env.view``'s layout."""
    obs_dim = config_int(config, "obs_dim", path)
    n = config_int(config, "n_pursuers", path)
    if obstacle_slots(obs_dim, n) is None:
        raise CheckpointError(
            f"checkpoint {path}: config obs_dim={obs_dim} does not fit n_pursuers={n} "
            "(expected 6 + 4 n_pursuers + 3 n_obstacle_obs)"
        )
    return obs_dim, n


def config_features(config: dict[str, Any], path: str | Path) -> tuple[int, int] | None:
    """``config["features"]``: None or ``(n_pursuers, n_obstacle_obs)`` of the layout.

    The range features (``agents.networks.range_features``) a MADDPG actor was trained
    with. Raises CheckpointError naming ``path`` when they do not fit ``obs_dim`` and
    ``n_pursuers``.
    """
    features = config.get("features")
    if features is None:
        return None
    ok = isinstance(features, list) and len(features) == 2
    ok = ok and all(isinstance(x, int) and not isinstance(x, bool) for x in features)
    n, obs_dim = config.get("n_pursuers"), config.get("obs_dim")
    if not ok or features[0] != n or obs_size(features[0], features[1]) != obs_dim:
        raise CheckpointError(
            f"checkpoint {path}: config features={features!r} is not "
            f"[n_pursuers, n_obstacle_obs] of this observation layout"
        )
    return int(features[0]), int(features[1])


ACTOR_FORMAT = "pursuit-actor-1"
"""The format tag of a shipped actor file (``agents/shipped/<method>/table1-<evader>.pt``):
the evaluation weights of a learned policy without its training state."""


def read_file_bytes(path: str | Path) -> bytes:
    """The bytes of the checkpoint file ``path``; CheckpointError naming it when missing."""
    p = Path(path)
    if not p.is_file():
        raise CheckpointError(f"checkpoint {p} does not exist")
    try:
        return p.read_bytes()
    except OSError as exc:
        raise CheckpointError(f"checkpoint {p} cannot be read: {exc}") from exc


def read_checkpoint(
    path: str | Path, name: str, fmt: str, method: str | None = None
) -> tuple[Path, dict[str, Any], dict[str, Any]]:
    """``(file, decoded dict, its config)`` of a checkpoint tagged ``fmt``, as data only.

    ``path`` is the file or a folder holding ``name``. The file is decoded once by
    ``read_tensor_data`` and must be a dict with ``format`` = ``fmt`` and a ``config``
    dict; with ``method``, a shipped ``pursuit-actor-1`` file of that method is accepted
    too (``check_actor_header``). CheckpointError names the file otherwise.
    """
    p = Path(path)
    if p.is_dir():
        p = p / name
    ck = read_tensor_data(read_file_bytes(p), p)
    if method is not None and isinstance(ck, dict) and ck.get("format") == ACTOR_FORMAT:
        return p, ck, check_actor_header(ck, p, method)
    if not isinstance(ck, dict) or ck.get("format") != fmt:
        also = f" nor a {ACTOR_FORMAT} actor file" if method is not None else ""
        raise CheckpointError(f"checkpoint {p} is not a {fmt} checkpoint{also}")
    if not isinstance(ck.get("config"), dict):
        raise CheckpointError(f"checkpoint {p} has no config dict")
    return p, ck, ck["config"]


def actor_args(
    config: dict[str, Any], path: str | Path
) -> tuple[int, int, list[float] | None, tuple[int, int] | None]:
    """``make_actor``'s arguments from a checkpoint's config, each checked.

    ``(obs_dim, hidden, obs_scale, features)``: the layout (``check_layout``), the hidden
    width, the observation scale and the range-feature setting.
    """
    obs_dim, _ = check_layout(config, path)
    hidden = config_int(config, "hidden", path)
    return obs_dim, hidden, config_scale(config, path, obs_dim), config_features(config, path)


def check_actor_header(ck: Any, path: str | Path, method: str) -> dict[str, Any]:
    """Check a decoded ``pursuit-actor-1`` file up to its state dicts; returns its config.

    The file must be a dict with ``format`` = ``ACTOR_FORMAT``, ``method`` = ``method``,
    an ``evader`` name (a learned evader's file: ``role`` "evader" and the ``opponent``
    pursuer method it was trained against instead), a ``config`` dict whose sizes fit the observation layout
    (``check_layout``, ``hidden``, ``obs_scale``, ``features``), a non-empty list of
    ``actors`` and a ``source`` dict. The state dicts themselves are checked by the
    policy that knows its network (``check_state_dict``). Raises CheckpointError naming
    ``path`` and what is wrong.
    """
    if not isinstance(ck, dict) or ck.get("format") != ACTOR_FORMAT:
        found = ck.get("format") if isinstance(ck, dict) else None
        raise CheckpointError(
            f"checkpoint {path} is not a {ACTOR_FORMAT} actor file (format {found!r})"
        )
    if ck.get("method") != method:
        raise CheckpointError(
            f"checkpoint {path} holds a {ck.get('method')!r} actor, not a {method!r} one"
        )
    role = ck.get("role", "pursuer")
    if role not in ("pursuer", "evader"):
        raise CheckpointError(f"checkpoint {path}: role {role!r} is not pursuer or evader")
    side = "opponent" if role == "evader" else "evader"
    if not isinstance(ck.get(side), str):
        raise CheckpointError(f"checkpoint {path} names no {side}")
    config = ck.get("config")
    if not isinstance(config, dict):
        raise CheckpointError(f"checkpoint {path} has no config dict")
    obs_dim, _ = check_layout(config, path)
    config_int(config, "hidden", path)
    config_scale(config, path, obs_dim)
    config_features(config, path)
    actors = ck.get("actors")
    if not isinstance(actors, list) or not actors:
        raise CheckpointError(f"checkpoint {path} has no list of actors")
    if not isinstance(ck.get("source"), dict):
        raise CheckpointError(f"checkpoint {path} has no source dict")
    return config


def read_actor_file(path: str | Path, method: str) -> dict[str, Any]:
    """Read a ``pursuit-actor-1`` file as data only and check it (``check_actor_header``).

    Returns the decoded dict with ``path`` (the file read) added. Raises CheckpointError
    naming the file when it is missing, damaged, foreign or of another method.
    """
    p = Path(path)
    ck = read_tensor_data(read_file_bytes(p), p)
    check_actor_header(ck, p, method)
    ck["path"] = str(p)
    return ck
