"""``report.html``: one self-contained page with the report, every trial and its replay.

The page opens from disk with no server and no network: its script and style are inline
(``eval/assets/``, plain JavaScript and a canvas), its figures are base64 PNGs, and its
data is one JSON block. It shows ``report.md`` (tables, the paper's numbers beside ours
with ``--paper``), a sortable and filterable table of every trial, and for a trial with a
recording (``eval.record``) a replay: robots, obstacles (moving ones too), the capture
zones and the pursuers' hull (filled while encircled), contacts and events on the
timeline, d_c / d_e / D_o / D_p under it, and the ``pursuit-demo`` command that runs the
trial alone. Each replay is packed small (``pack_replay``) and unpacked only when opened,
so a grid of thousands of trials stays one page that loads in about a second
(docs/eval.md). ``python -m eval.html DIR`` rebuilds the page of a results folder.
"""

from __future__ import annotations

import argparse
import base64
import hashlib
import html
import json
import math
import re
import shlex
import sys
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from eval.grid import read_trials_lenient
from eval.record import RECORD_DIR, RecordingError, load, record_name
from pursuit_env.files import write_atomic

ASSETS = Path(__file__).with_name("assets")
"""The page's script and style, inlined into every page."""

MAX_FRAMES = 600
"""Frames of a replay at most: longer trials are drawn every k-th step (the last step
always), which keeps a 5,000-trial page small; the recording keeps every step."""

QUANTUM = 0.01
"""Position and distance resolution of a replay [m] (under a pixel at any zoom the page
draws)."""

_INF = 32767
"""The int16 code of a distance that is infinite or undefined (no obstacle, no teammate)."""

TABLE_COLUMNS = ("method", "evader", "scenario", "n_pursuers", "init", "seed", "outcome",
                 "success", "capture_time", "collisions", "escapable")  # fmt: skip
"""The ``trials.csv`` columns the trials table shows (t_c is ``capture_time``, contacts
``collisions``)."""


def _int16(a: np.ndarray) -> np.ndarray:
    """Values already in int16's range as int16 (ValueError if one is not)."""
    if a.size and (a.min() < -32768 or a.max() > 32767):
        raise ValueError("out of int16 range")
    return a.astype("<i2")


def pack_replay(rec: dict[str, np.ndarray], scene: str) -> dict[str, Any]:
    """One recording as the page's replay entry: a small header and a packed blob.

    The blob is zlib-compressed little-endian int16: the robots' positions and the
    movers' offsets as frame-to-frame differences in ``QUANTUM`` units (the first frame is
    in the header), then d_c, d_e, D_o, D_p per frame in ``QUANTUM`` units (``_INF`` for
    infinite), then the encircled flag per frame (int8). ``scene`` names the entry of the
    page's scene table the trial ran in.
    """
    pos = rec["positions"].astype(np.float64)
    mov = rec["mover_offsets"].astype(np.float64)
    n_steps = len(pos)
    stride = max(1, math.ceil((n_steps - 1) / (MAX_FRAMES - 1)))
    idx = np.arange(0, n_steps, stride)
    if idx[-1] != n_steps - 1:
        idx = np.append(idx, n_steps - 1)
    q = np.rint(pos[idx] / QUANTUM).astype(np.int64)
    qm = np.rint(mov[idx] / QUANTUM).astype(np.int64)
    met = rec["metrics"][idx].astype(np.float64)
    bad = ~np.isfinite(met) | (np.abs(met) > 327.0)
    qd = np.where(bad, _INF, np.rint(np.where(bad, 0.0, met) / QUANTUM)).astype(np.int64)
    parts = [
        _int16(np.diff(q, axis=0)).tobytes(),
        _int16(np.diff(qm, axis=0)).tobytes(),
        _int16(qd).tobytes(),
        rec["encircled"][idx].astype(np.int8).tobytes(),
    ]
    blob = base64.b64encode(zlib.compress(b"".join(parts), 9)).decode()
    t = rec["time"].astype(np.float64)
    meta = json.loads(str(rec["meta"]))
    dt = float(meta.get("dt", t[1] - t[0] if len(t) > 1 else 0.0))

    def times(values: np.ndarray) -> list[float | None]:
        return [round(float(v), 3) if math.isfinite(v) else None for v in values]

    return {
        "scene": scene,
        "frames": len(idx),
        "stride": int(stride),
        "steps": int(n_steps - 1),
        "dt": dt,
        "t_end": round(float(t[-1]), 3),
        "first": (q[0] * QUANTUM).round(2).tolist(),
        "first_movers": (qm[0] * QUANTUM).round(2).tolist(),
        "n": int(rec["n_pursuers"]),
        "radius": rec["radius"].round(4).tolist(),
        "capture_radius": float(rec["capture_radius"]),
        "sensing_range": float(rec["sensing_range"]),
        "limited_views": bool(rec["limited_views"]),
        "dynamics": [str(d) for d in rec["dynamics"]],
        "contacts": rec["contacts"].astype(int).tolist(),
        "captures": times(rec["evader_capture_time"].reshape(-1)),
        "encirclement": times(np.array([float(rec["encirclement_time"])]))[0],
        "blob": blob,
    }


def scene_entry(rec: dict[str, np.ndarray]) -> tuple[str, dict[str, Any]]:
    """The scene of a recording (obstacles, movers, space limit [m]) and its short id."""

    def polys(verts: np.ndarray, sizes: np.ndarray) -> list[list[list[float]]]:
        out, k = [], 0
        for s in sizes.tolist():
            out.append(verts[k : k + s].astype(np.float64).round(3).tolist())
            k += s
        return out

    entry = {
        "obstacles": polys(rec["obstacle_vertices"], rec["obstacle_sizes"]),
        "movers": polys(rec["mover_vertices"], rec["mover_sizes"]),
        "space_limit": rec["space_limit"].round(3).tolist() or None,
    }
    key = hashlib.sha1(json.dumps(entry, sort_keys=True).encode()).hexdigest()[:10]
    return key, entry


_IMG = re.compile(r"!\[([^\]]*)\]\(([^)\s]+)\)")
_LINK = re.compile(r"\[([^\]]+)\]\(([^)\s]+)\)")


def _inline(text: str, base: Path) -> str:
    """One line of markdown as HTML: images inline (base64 PNG), code, bold, italics."""
    out = html.escape(text, quote=False)

    def img(m: re.Match) -> str:
        path = base / html.unescape(m.group(2))
        try:
            data = base64.b64encode(path.read_bytes()).decode()
        except OSError:
            return f'<span class="missing">[figure {html.escape(m.group(2))} missing]</span>'
        return f'<img alt="{m.group(1)}" src="data:image/png;base64,{data}">'

    out = _IMG.sub(img, out)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    out = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", out)
    out = re.sub(r"(?<![*\w])\*([^*\s][^*]*)\*(?![*\w])", r"<em>\1</em>", out)
    out = _LINK.sub(r"\1", out)  # links to other files of the repository: their text
    return out


def markdown_html(text: str, base: Path) -> str:
    """The markdown of ``report.md`` (headings, paragraphs, tables, code, lists) as HTML.

    Image paths are relative to ``base``, the folder of ``report.md``.
    """
    lines = text.splitlines()
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("```"):
            j = i + 1
            while j < len(lines) and not lines[j].startswith("```"):
                j += 1
            out.append("<pre>" + html.escape("\n".join(lines[i + 1 : j])) + "</pre>")
            i = j + 1
            continue
        m = re.match(r"(#{1,6}) (.*)", line)
        if m:
            k = len(m.group(1))
            out.append(f"<h{k}>{_inline(m.group(2), base)}</h{k}>")
            i += 1
            continue
        if line.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                rows.append([c.strip() for c in lines[i].strip().strip("|").split("|")])
                i += 1
            body = [r for r in rows[1:] if not all(re.fullmatch(r":?-+:?", c) for c in r)]
            head = "".join(f"<th>{_inline(c, base)}</th>" for c in rows[0])
            cells = "".join(
                "<tr>" + "".join(f"<td>{_inline(c, base)}</td>" for c in r) + "</tr>" for r in body
            )
            out.append(
                f'<div class="scroll"><table class="md"><thead><tr>{head}</tr></thead>'
                f"<tbody>{cells}</tbody></table></div>"
            )
            continue
        if re.match(r"[-*] ", line):
            items: list[list[str]] = []
            while i < len(lines) and (
                re.match(r"[-*] ", lines[i]) or (items and re.match(r"\s+\S", lines[i]))
            ):
                if re.match(r"[-*] ", lines[i]):
                    items.append([lines[i][2:]])
                else:  # an indented line continues the item
                    items[-1].append(lines[i].strip())
                i += 1
            lis = "".join(f"<li>{_inline(' '.join(it), base)}</li>" for it in items)
            out.append(f"<ul>{lis}</ul>")
            continue
        if not line.strip():
            i += 1
            continue
        para = []
        while (
            i < len(lines)
            and lines[i].strip()
            and not lines[i].startswith(("```", "|", "#"))
            and not re.match(r"[-*] ", lines[i])
        ):
            para.append(lines[i])
            i += 1
        out.append("<p>" + _inline(" ".join(para), base) + "</p>")
    return "\n".join(out)


def page_data(grids: list[tuple[str, Path]]) -> dict[str, Any]:
    """The page's data: every grid's trials (rows of ``TABLE_COLUMNS``), replays, scenes.

    ``grids`` holds (label, folder) pairs; a trial whose recording is missing or cannot be
    read has no replay (the page says "no recording"), and a ``trials.csv`` with damaged
    lines shows the rows it still holds (the page says how many lines it skipped).
    """
    scenes: dict[str, Any] = {}
    trials: list[list[Any]] = []
    replays: list[dict[str, Any] | None] = []
    info = []
    for g, (label, folder) in enumerate(grids):
        rows, skipped = read_trials_lenient(folder / "trials.csv")
        grid_json = folder / "grid.json"
        demo = "pursuit-demo"
        if grid_json.is_file():
            demo += f" --grid {shlex.quote(str(grid_json))}"
        info.append({"label": label, "skipped": skipped, "demo": demo, "rows": len(rows)})
        for row in rows:
            cells: list[Any] = [g]
            for k in TABLE_COLUMNS:
                v = row[k]
                if k in ("n_pursuers", "seed", "success", "collisions", "escapable"):
                    cells.append(int(v))
                elif k == "capture_time":
                    f = float(v)
                    cells.append(round(f, 2) if math.isfinite(f) else None)
                else:
                    cells.append(v)
            try:
                rec = load(folder / RECORD_DIR / record_name(row))
                key, scene = scene_entry(rec)
                scenes.setdefault(key, scene)
                replays.append(pack_replay(rec, key))
            except (RecordingError, ValueError, KeyError, TypeError, json.JSONDecodeError):
                replays.append(None)
            trials.append(cells)
    return {
        "columns": ["grid", *TABLE_COLUMNS],
        "grids": info,
        "trials": trials,
        "replays": replays,
        "scenes": scenes,
    }


def render_page(title: str, body_html: str, data: dict[str, Any]) -> str:
    """The whole page as one string (script, style and data inline)."""
    js = (ASSETS / "report.js").read_text()
    css = (ASSETS / "report.css").read_text()
    blob = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(title)}</title>"
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<style>{css}</style></head><body>"
        f'<main><section id="report">{body_html}</section>'
        '<section id="trials-section"><h2>Trials</h2><div id="trials"></div></section>'
        "</main>"
        '<div id="replay" hidden></div>'
        f'<script type="application/json" id="data">{blob}</script>'
        f"<script>{js}</script></body></html>\n"
    )


def write_html(out: Path, grids: list[tuple[str, Path]], markdown: str) -> Path:
    """Write ``out/report.html`` (atomically) from ``report.md``'s text and the grids' files.

    Args:
        out: The folder of ``report.md``; image paths in ``markdown`` are relative to it.
        grids: (label, folder) of each grid whose trials the page lists ("" for a lone
            grid; the experiment's key with ``--paper``).
        markdown: The text of ``report.md``.

    Returns:
        The page's path.
    """
    first = next((ln[2:] for ln in markdown.splitlines() if ln.startswith("# ")), "Report")
    page = render_page(first, markdown_html(markdown, out), page_data(grids))
    path = out / "report.html"
    write_atomic(path, page)
    return path


EXPERIMENTS_FILE = "experiments.json"
"""In a ``--paper`` folder: the experiments' keys in the paper's order (a JSON list)."""


def main(argv: list[str] | None = None) -> int:
    """``python -m eval.html DIR``: rebuild ``DIR/report.html`` from the folder's files.

    DIR is a grid's folder, or a ``--paper`` folder (its experiments are its sub-folders
    holding a ``trials.csv``).
    """
    ap = argparse.ArgumentParser(prog="python -m eval.html", description=main.__doc__)
    ap.add_argument("folder", help="a results folder (pursuit-eval --out)")
    args = ap.parse_args(argv)
    out = Path(args.folder)
    if not out.is_dir():
        print(f"eval.html: error: {out} is not a folder", file=sys.stderr)
        return 2
    md = out / "report.md"
    text = md.read_text(errors="replace") if md.is_file() else f"# Results in {out.name}\n"
    if (out / "trials.csv").is_file():
        grids = [("", out)]
    else:  # --paper's order (its EXPERIMENTS_FILE), then any other folder by name
        listed = out / EXPERIMENTS_FILE
        order = json.loads(listed.read_text()) if listed.is_file() else []
        if not (isinstance(order, list) and all(isinstance(k, str) for k in order)):
            print(f"eval.html: error: {listed} is not a list of names", file=sys.stderr)
            return 2
        subs = sorted((p.parent for p in out.glob("*/trials.csv")),
                      key=lambda d: (order.index(d.name) if d.name in order else len(order),
                                     d.name))  # fmt: skip
        grids = [(d.name, d) for d in subs]
    print(write_html(out, grids, text))
    return 0


if __name__ == "__main__":
    sys.exit(main())
