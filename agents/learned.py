"""Learned pursuers at execution: the MADDPG actor network, SB3's policy, their loaders.

``training`` imports the network from here to train it; ``agents`` never imports
``training``, and torch is imported only when a learned policy is made. A MADDPG
checkpoint is a ``torch.save`` dict of tensors and plain containers: ``format``
("pursuit-maddpg-1"), ``config`` (obs_dim, n_pursuers, hidden, obs_scale, ...),
``actors`` (one state dict per pursuer) and the resume state. Checkpoints are read as
data only (``read_tensor_data``: zip CRCs, ``torch.load(weights_only=True)``, a plain
data check) and checked when a policy is made; errors are ``CheckpointError`` naming the
file. See docs/checkpoints.md.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from pursuit_env import AgentView, encode
from pursuit_env.view import obs_size, obstacle_entry, obstacle_slots, robot_entry

FORMAT = "pursuit-maddpg-1"


def observation_scale(
    n_pursuers: int,
    n_obstacle_obs: int,
    speed: float,
    accel: float,
    length: float,
    obstacle_length: float | None = None,
) -> np.ndarray:
    """Per-entry factors that bring ``encode`` vectors to order one (see ``pursuit_env.view``).

    Velocities are divided by ``speed`` [m/s], accelerations by ``accel`` [m/s^2],
    positions and offsets by ``length`` [m], the offsets to the nearest obstacle points
    by ``obstacle_length`` [m] (default ``length``; a short one makes a near wall stand
    out); obstacle flags stay 1.
    """
    ol = length if obstacle_length is None else obstacle_length
    n, k = n_pursuers, n_obstacle_obs
    s = np.empty(obs_size(n, k), np.float32)
    s[0:2], s[2:4], s[4:6] = 1 / speed, 1 / accel, 1 / length
    for j in range(n):
        e = robot_entry(j)
        s[e : e + 2] = 1 / length
        s[e + 2 : e + 4] = 1 / speed
    for j in range(k):
        e = obstacle_entry(n, j)
        s[e : e + 2] = 1 / ol
        s[e + 2] = 1.0
    return s


def make_actor(
    obs_dim: int,
    hidden: int = 64,
    scale: Any = None,
    features: tuple[int, int] | None = None,
) -> Any:
    """The actor: obs -> hidden -> hidden -> 2, tanh-bounded (torch.nn.Module).

    With ``scale`` (a length-``obs_dim`` vector, see ``observation_scale``) the input
    is first multiplied by it (a fixed buffer, saved in the state dict). With
    ``features = (n_pursuers, n_obstacle_obs)`` the (scaled) input is then extended by
    ``range_features`` (no parameters).
    """
    from torch import nn

    layers: list[Any] = []
    if scale is not None:
        layers.append(_scale_module(_tensor(scale)))
    width = obs_dim
    if features is not None:
        layers.append(range_features(*features))
        width += n_range_features(*features)
    return nn.Sequential(
        *layers,
        nn.Linear(width, hidden),
        nn.ReLU(),
        nn.Linear(hidden, hidden),
        nn.ReLU(),
        nn.Linear(hidden, 2),
        nn.Tanh(),
    )


def _tensor(x: Any) -> Any:
    import torch

    return torch.as_tensor(np.asarray(x, np.float32))


def n_range_features(n_pursuers: int, n_obstacle_obs: int) -> int:
    """How many entries ``range_features`` appends: two per other robot and per obstacle slot."""
    return 2 * (n_pursuers + n_obstacle_obs)


def range_features(n_pursuers: int, n_obstacle_obs: int) -> Any:
    """A module appending each offset's length and approach speed to an observation.

    For every other robot (in the observation's order) and every obstacle slot of the
    ``pursuit_env.view`` layout, the length of the offset (the range, in the units the
    input is scaled to: m / length) and the speed at which that range is closing
    (positive when approaching; the own velocity for obstacles, the relative velocity
    for robots; in the velocity's units). An empty obstacle slot gives 0 and 0. A
    range is a norm, which a small ReLU network can only approximate piecewise; near
    a wall or a teammate the piecewise approximation is where contacts come from, so
    the ranges are handed to it. Fixed arithmetic, no parameters, nothing in the
    state dict.
    """
    import torch
    from torch import nn

    n, k = n_pursuers, n_obstacle_obs
    off, vel, sign = [], [], []
    for j in range(n):  # other robots: offset, then relative velocity
        off.append([robot_entry(j), robot_entry(j) + 1])
        vel.append([robot_entry(j) + 2, robot_entry(j) + 3])
        sign.append(-1.0)  # o' = v_rel: the range closes at -o . v_rel / |o|
    for j in range(k):  # obstacle slots: the offset; the own velocity is at 0
        off.append([obstacle_entry(n, j), obstacle_entry(n, j) + 1])
        vel.append([0, 1])
        sign.append(1.0)  # a static point: o' = -v, the range closes at o . v / |o|

    class RangeFeatures(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.register_buffer("off", torch.tensor(off), persistent=False)
            self.register_buffer("vel", torch.tensor(vel), persistent=False)
            self.register_buffer("sign", torch.tensor(sign), persistent=False)

        def forward(self, x: Any) -> Any:
            o = x[..., self.off]  # (..., F, 2)
            w = x[..., self.vel] * self.sign[:, None]
            r = torch.sqrt((o * o).sum(-1) + 1e-12)
            closing = (o * w).sum(-1) / (r + 1e-6)
            return torch.cat([x, r, closing], dim=-1)

    return RangeFeatures()


def _scale_module(scale: Any) -> Any:
    """A fixed elementwise input scaling as a torch module (torch imported lazily)."""
    from torch import nn

    class Scale(nn.Module):
        def __init__(self, s: Any) -> None:
            super().__init__()
            self.register_buffer("scale", s)

        def forward(self, x: Any) -> Any:
            return x * self.scale

    return Scale(scale)


def checked_observation(view: AgentView, path: str, config: dict[str, Any]) -> np.ndarray:
    """``encode(view)``, after checking the view against a checkpoint's config.

    Raises ValueError naming ``path`` when the team size or observation size differs.
    """
    n = int(config["n_pursuers"])
    if view.n_pursuers != n:
        raise ValueError(
            f"checkpoint {path} was trained with n_pursuers={n}, the env has {view.n_pursuers}"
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


def _check_layout(config: dict[str, Any], path: str | Path) -> tuple[int, int]:
    """``(obs_dim, n_pursuers)`` after checking that they fit ``pursuit_env.view``'s layout."""
    obs_dim = config_int(config, "obs_dim", path)
    n = config_int(config, "n_pursuers", path)
    if obstacle_slots(obs_dim, n) is None:
        raise CheckpointError(
            f"checkpoint {path}: config obs_dim={obs_dim} does not fit n_pursuers={n} "
            "(expected 6 + 4 n_pursuers + 3 n_obstacle_obs)"
        )
    return obs_dim, n


def read_maddpg(path: str | Path) -> dict[str, Any]:
    """Read and check a ``pursuit-maddpg-1`` file (data only; see ``read_tensor_data``).

    ``path`` is the file or a folder holding ``maddpg.pt``. Checks the format tag, the
    config's sizes, that there is one actor per pursuer, and each actor's keys, shapes,
    dtype and finiteness. Returns the dict with ``path`` (the file read) and
    ``actor_args`` (``make_actor``'s arguments: obs_dim, hidden, obs_scale, features)
    added. Raises CheckpointError naming the file and what is wrong.
    """
    p = Path(path)
    if p.is_dir():
        p = p / "maddpg.pt"
    if not p.is_file():
        raise CheckpointError(f"checkpoint {p} does not exist")
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise CheckpointError(f"checkpoint {p} cannot be read: {exc}") from exc
    ck = read_tensor_data(data, p)
    if not isinstance(ck, dict) or ck.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {p} is not a {FORMAT} checkpoint")
    config = ck.get("config")
    if not isinstance(config, dict):
        raise CheckpointError(f"checkpoint {p} has no config dict")
    obs_dim, n = _check_layout(config, p)
    hidden = config_int(config, "hidden", p)
    scale = config_scale(config, p, obs_dim)
    features = config.get("features")
    feats = None
    if features is not None:
        ok = isinstance(features, list) and len(features) == 2
        ok = ok and all(isinstance(x, int) and not isinstance(x, bool) for x in features)
        if not ok or features[0] != n or obs_size(features[0], features[1]) != obs_dim:
            raise CheckpointError(
                f"checkpoint {p}: config features={features!r} is not "
                f"[n_pursuers, n_obstacle_obs] of this observation layout"
            )
        feats = (int(features[0]), int(features[1]))
    actors = ck.get("actors")
    if not isinstance(actors, list):
        raise CheckpointError(f"checkpoint {p} has no list of actors")
    if len(actors) != n:
        raise CheckpointError(f"checkpoint {p} holds {len(actors)} actors for n_pursuers={n}")
    expected = make_actor(obs_dim, hidden, scale, feats).state_dict()
    for k, state in enumerate(actors):
        check_state_dict(state, expected, p, f"actor {k}")
    ck["path"] = str(p)
    ck["actor_args"] = (obs_dim, hidden, scale, feats)
    return ck


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Read a MADDPG checkpoint as data only (``read_maddpg``); errors name the file."""
    return read_maddpg(path)


class LearnedPursuer:
    """A trained MADDPG actor as a per-robot Policy (``make_policy("maddpg", checkpoint=)``).

    Each pursuer runs the actor trained for its index on ``encode(view)``. The
    checkpoint is read as data only and checked when the policy is made (see
    ``read_maddpg``); the first ``act`` checks the view against it (observation size,
    number of pursuers) and raises ValueError naming the file and what does not match.
    """

    def __init__(self, checkpoint: str | Path | None = None) -> None:
        """Load ``checkpoint`` (a file, or a folder holding ``maddpg.pt``)."""
        if checkpoint is None:
            raise ValueError("maddpg needs checkpoint=PATH (e.g. checkpoints/maddpg/table1-gp)")
        import torch

        self._torch = torch
        with torch.random.fork_rng(devices=[]):  # building the nets leaves torch's RNG alone
            ck = read_maddpg(checkpoint)
            self.path = ck["path"]
            self.config = ck["config"]
            self.actors = []
            for k, state in enumerate(ck["actors"]):
                net = make_actor(*ck["actor_args"])
                try:
                    net.load_state_dict(state)
                except RuntimeError as exc:
                    raise CheckpointError(
                        f"checkpoint {self.path}: actor {k} does not fit: {exc}"
                    ) from None
                net.eval()
                self.actors.append(net)

    def reset(self, seed: int | None = None) -> None:
        """Nothing to forget (the actor is deterministic)."""

    def act(self, view: AgentView) -> np.ndarray:
        """The actor's action for this robot's observation."""
        obs = checked_observation(view, self.path, self.config)
        with self._torch.no_grad():
            a = self.actors[view.index](self._torch.as_tensor(obs[None, :]))[0].numpy()
        return a.astype(np.float32)


SB3_FORMAT = "pursuit-sb3-1"

SB3_WEIGHTS = ("policy.pth", "policy.optimizer.pth")
"""The members of an SB3 zip this project reads (with ``read_tensor_data``). The
zip's ``data`` member (SB3's JSON, with cloudpickled entries) is never read."""


def sb3_paths(checkpoint: str | Path) -> tuple[Path, Path]:
    """``(sb3.zip, config.json)`` of a checkpoint folder, or of a zip and its folder.

    Raises CheckpointError naming the path given, or the file that is missing.
    """
    p = Path(checkpoint)
    if p.is_dir():
        zip_path = p / "sb3.zip"
    elif p.is_file():
        zip_path = p
    else:
        raise CheckpointError(f"checkpoint {p} does not exist")
    cfg_path = zip_path.parent / "config.json"
    for f in (zip_path, cfg_path):
        if not f.is_file():
            raise CheckpointError(f"checkpoint {f} does not exist")
    return zip_path, cfg_path


def read_sb3_config(cfg_path: str | Path) -> dict[str, Any]:
    """Read and check an SB3 checkpoint's ``config.json`` (format, sizes, obs_scale).

    Raises CheckpointError naming the file and the field that is wrong.
    """
    import json

    p = Path(cfg_path)
    try:
        config = json.loads(p.read_text())
    except (OSError, ValueError) as exc:  # UnicodeDecodeError and JSONDecodeError too
        raise CheckpointError(f"checkpoint {p} is not readable JSON: {exc}") from None
    if not isinstance(config, dict) or config.get("format") != SB3_FORMAT:
        raise CheckpointError(f"checkpoint {p} is not a {SB3_FORMAT} config")
    obs_dim, _ = _check_layout(config, p)
    config_int(config, "hidden", p)
    if config_scale(config, p, obs_dim) is None:
        raise CheckpointError(f"checkpoint {p}: config obs_scale is missing")
    return config


def read_sb3_weights(
    zip_path: str | Path, members: tuple[str, ...] = SB3_WEIGHTS[:1]
) -> dict[str, Any]:
    """SB3 zip members as data only: ``{"policy": state dict, ...}`` (names without ``.pth``).

    Each member is read through ``zipfile`` (which checks its CRC-32) and decoded with
    ``read_tensor_data``. Raises CheckpointError naming the zip (and member) when the
    archive is damaged, a member is missing, or a member is not plain tensor data.
    """
    p = Path(zip_path)
    out = {}
    try:
        with zipfile.ZipFile(p) as z:
            names = set(z.namelist())
            for m in members:
                if m not in names:
                    raise CheckpointError(
                        f"checkpoint {p} is not a readable SB3 model: it has no {m}"
                    )
                out[m.removesuffix(".pth")] = z.read(m)
    except CheckpointError:
        raise
    except Exception as exc:  # BadZipFile, a bad CRC, truncation, zlib errors, OSError
        raise CheckpointError(
            f"checkpoint {p} is not a readable SB3 model (damaged or not a zip archive: "
            f"{type(exc).__name__}: {exc})"
        ) from exc
    return {k: read_tensor_data(v, f"{p}:{k}.pth") for k, v in out.items()}


def sb3_policy(config: dict[str, Any]) -> Any:
    """A fresh SB3 ``ActorCriticPolicy`` for a ``pursuit-sb3-1`` config (weights untrained).

    Observation space: ``obs_dim`` unbounded float32 entries; action space: [-1, 1]^2;
    ``net_arch = [hidden, hidden]``, SB3's defaults otherwise (tanh, a diagonal Gaussian),
    as ``training.sb3`` trains it.
    """
    import gymnasium
    from stable_baselines3.common.policies import ActorCriticPolicy

    obs_dim, hidden = int(config["obs_dim"]), int(config["hidden"])
    obs_space = gymnasium.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
    act_space = gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float32)
    return ActorCriticPolicy(obs_space, act_space, lambda _: 0.0, net_arch=[hidden, hidden])


class SB3Pursuer:
    """A trained PS-PPO policy (stable-baselines3) as a per-robot Policy.

    ``make_policy("sb3", checkpoint=DIR)``: ``DIR`` holds ``sb3.zip`` and
    ``config.json`` (written by ``pursuit-train --algo sb3``). The policy network is
    rebuilt from ``config.json`` (``sb3_policy``) and given the weights of the zip's
    ``policy.pth``, read as data only; SB3's ``PPO.load`` is not used (it unpickles the
    zip's ``data`` entry with cloudpickle). Every pursuer runs the one shared network on
    its own scaled ``encode(view)``, deterministically. A missing, damaged or mismatched
    checkpoint raises CheckpointError (a ValueError) naming the file and the mismatch.
    """

    def __init__(self, checkpoint: str | Path | None = None) -> None:
        """Load ``checkpoint`` (a folder, or its ``sb3.zip``)."""
        if checkpoint is None:
            raise ValueError("sb3 needs checkpoint=PATH (e.g. checkpoints/sb3/table1-gp)")
        import torch

        self._torch = torch
        zip_path, cfg_path = sb3_paths(checkpoint)
        self.config = read_sb3_config(cfg_path)
        state = read_sb3_weights(zip_path)["policy"]
        with torch.random.fork_rng(devices=[]):  # building the net leaves torch's RNG alone
            self.model = sb3_policy(self.config)
        check_state_dict(state, self.model.state_dict(), zip_path, "policy.pth")
        self.model.load_state_dict(state)
        self.model.set_training_mode(False)
        self.path = str(zip_path)
        self.scale = np.asarray(self.config["obs_scale"], np.float32)

    def reset(self, seed: int | None = None) -> None:
        """Nothing to forget (the policy is deterministic)."""

    def act(self, view: AgentView) -> np.ndarray:
        """The shared policy's mean action for this robot's observation."""
        obs = checked_observation(view, self.path, self.config)
        with self._torch.no_grad():  # the policy's mean action, as predict() gives it
            x = self._torch.as_tensor((obs * self.scale)[None], dtype=self._torch.float32)
            a = self.model.get_distribution(x).get_actions(deterministic=True)[0].numpy()
        return np.clip(np.asarray(a, np.float32), -1.0, 1.0)
