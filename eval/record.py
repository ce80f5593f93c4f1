"""Recorded trials: one compressed ``.npz`` per trial in ``recordings/`` beside ``trials.csv``.

A recording holds what the replay of ``report.html`` draws and what a researcher asks of
one trial: every robot's position per step, the moving obstacles' translations, the
contacts (step, pair kind and the two bodies), the captures and the encirclement, and
d_c / d_e / D_o / D_p per step, with the scene it ran in (obstacles, space limit, radii,
capture radius, sensing range, dynamics). Positions and distances are float32 (m), times
float32 or float64 (s). Files are written whole (``pursuit_env.files.write_atomic``) by
the driver before the trial's row of ``trials.csv``, so a row always has its recording
unless the recording was removed or damaged later; ``load`` reads them as data only.
"""

from __future__ import annotations

import hashlib
import io
import json
import re
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from eval.rollout import CONTACT_INFO_KEYS, Episode
from pursuit_env.physics import CONTACT_KINDS

RECORD_DIR = "recordings"
"""The folder of a grid's recordings, beside its ``trials.csv``."""

METRICS = ("capture_distance", "encirclement_distance", "min_obstacle_distance",
           "min_pursuer_distance")  # fmt: skip
"""The columns of a recording's ``metrics``: d_c, d_e, D_o, D_p [m]."""

KEYS = (
    "meta", "time", "positions", "metrics", "encircled", "contacts", "mover_offsets",
    "evader_capture_time", "encirclement_time", "obstacle_vertices", "obstacle_sizes",
    "mover_vertices", "mover_sizes", "space_limit", "radius", "capture_radius",
    "sensing_range", "limited_views", "dynamics", "n_pursuers",
)  # fmt: skip
"""The arrays every recording holds (``load`` checks them)."""


class RecordingError(ValueError):
    """A recording that is missing, not an ``.npz`` of this format, or damaged."""


def record_name(row: dict[str, Any]) -> str:
    """The file name of a trial's recording, from its ``trials.csv`` key columns.

    Readable (method, evader, scenario file stem, team size, init, seed) and unique: a
    short hash of the whole key tells apart two scenario files of the same stem.
    """
    key = "|".join(str(row[k]) for k in ("method", "evader", "scenario", "n_pursuers",
                                         "init", "seed"))  # fmt: skip
    digest = hashlib.sha1(key.encode()).hexdigest()[:8]
    stem = Path(str(row["scenario"])).stem
    text = (
        f"{row['method']}_{row['evader']}_{stem}_n{row['n_pursuers']}_{row['init']}_s{row['seed']}"
    )
    return re.sub(r"[^A-Za-z0-9_.-]", "-", text) + f"-{digest}.npz"


def _polygons(parts: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Convex parts as stacked vertices (V, 2) [m] and the vertex count of each part."""
    if not parts:
        return np.zeros((0, 2), np.float32), np.zeros(0, np.int32)
    verts = np.concatenate([np.asarray(p, float).reshape(-1, 2) for p in parts])
    return verts.astype(np.float32), np.array([len(p) for p in parts], np.int32)


def _gap_to_parts(point: np.ndarray, radius: float, parts: list[np.ndarray]) -> float:
    """The gap [m] between a disk (centre ``point``, ``radius``) and the nearest part."""
    from shapely.geometry import Point, Polygon

    if not parts:
        return np.inf
    p = Point(float(point[0]), float(point[1]))
    return min(Polygon(q).distance(p) for q in parts) - radius


def contact_events(ep: Episode) -> np.ndarray:
    """The contacts of an episode: rows (step, kind, a, b), int32.

    ``step`` is the step at whose end the contact had begun, ``kind`` an index into
    ``CONTACT_KINDS``, ``a`` and ``b`` robot indices (pursuers then evaders; ``b`` = -1
    for an obstacle): the pairs pymunk reported (``env.contact_log``, recorded by
    ``rollout``).
    """
    return np.asarray(ep.trajectory["contact_pairs"], np.int32).reshape(-1, 4)


def encode(ep: Episode, env: Any, row: dict[str, Any]) -> bytes:
    """The ``.npz`` bytes of one trial's recording (``row``: its ``trials.csv`` row)."""
    p = env.params
    traj = ep.trajectory
    scene = p.scenario
    obst, obst_n = _polygons(list(scene.static_parts()))
    movers, movers_n = _polygons([mo.vertices for mo in scene.moving_obstacles])
    limit = p.space_limit
    meta = {k: row[k] for k in ("method", "evader", "scenario", "n_pursuers", "init", "seed",
                                "outcome")}  # fmt: skip
    meta["dt"] = float(p.dt)
    arrays = {
        "meta": np.array(json.dumps(meta)),
        "time": traj["time"].astype(np.float32),
        "positions": traj["positions"].astype(np.float32),
        "metrics": np.stack([traj[m] for m in METRICS], axis=1).astype(np.float32),
        "encircled": traj["encircled"].astype(np.int8),
        "contacts": contact_events(ep),
        "mover_offsets": traj["mover_offsets"].astype(np.float32),
        "evader_capture_time": traj["evader_capture_time"].astype(np.float64),
        "encirclement_time": np.array(ep.encirclement_time, np.float64),
        "obstacle_vertices": obst,
        "obstacle_sizes": obst_n,
        "mover_vertices": movers,
        "mover_sizes": movers_n,
        "space_limit": np.array([] if limit is None else limit, np.float64),
        "radius": np.asarray(p.radius, np.float64),
        "capture_radius": np.array(p.capture_radius, np.float64),
        "sensing_range": np.array(p.config.sensing_range, np.float64),
        "limited_views": np.array(bool(p.config.limited_views)),
        "dynamics": np.array(list(p.dynamics), dtype="U8"),
        "n_pursuers": np.array(p.n_pursuers, np.int64),
    }
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def load(path: Path) -> dict[str, np.ndarray]:
    """The arrays of a recording (``KEYS``), read as data only (no pickle).

    Raises:
        RecordingError: the file is missing, not an ``.npz``, lacks an array, or its
            arrays disagree in length; the message names the file.
    """
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in KEYS if k in z.files}
    except FileNotFoundError:
        raise RecordingError(f"{path}: no recording") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise RecordingError(f"{path}: not a readable recording ({exc})") from None
    missing = [k for k in KEYS if k not in data]
    if missing:
        raise RecordingError(f"{path}: not a recording of this format (no {missing})")
    t = len(data["time"])
    pos = data["positions"]
    if (
        t == 0
        or pos.ndim != 3
        or pos.shape[0] != t
        or pos.shape[2] != 2
        or data["metrics"].shape != (t, len(METRICS))
        or len(data["encircled"]) != t
        or data["mover_offsets"].shape[0] != t
        or len(data["radius"]) != pos.shape[1]
    ):
        raise RecordingError(f"{path}: arrays of inconsistent lengths")
    return data


assert len(CONTACT_INFO_KEYS) == len(CONTACT_KINDS)
