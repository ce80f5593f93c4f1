"""Recorded trials and report.html: the recordings, the page's data, and the page in Chromium.

The browser tests drive the system Chromium (``/usr/bin/chromium``, Debian's ``chromium``;
``make test-full`` installs it) through Playwright; they skip, saying why, where either is
missing. The grid: two pursuers with the direct method against GP and Random evaders on
the open plane, the evader a little faster than usual (0.29 m/s): GP escapes after a
contact, Random is captured.
"""

from __future__ import annotations

import contextlib
import io
import json
import shlex
import shutil
from pathlib import Path

import numpy as np
import pytest

from eval import demo
from eval.grid import Grid, read_trials, run_grid
from eval.html import main as html_main
from eval.html import page_data, write_html
from eval.record import RECORD_DIR, load, record_name
from eval.report import write_report
from eval.summary import summarise

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]  # fmt: skip
PURSUER_RGB = (31, 95, 214)  # eval/assets/report.js COLOR.pursuer
EVADER_RGB = (224, 32, 28)  # COLOR.evader


def _grid() -> Grid:
    return Grid(["direct"], ["gp", "random"], ["open"], [2], trials=2,
                env={"evader_speed": 0.29})  # fmt: skip


def _build(out: Path) -> list[dict[str, str]]:
    grid = _grid()
    rows = run_grid(grid, out, workers=1, progress=False)
    report = write_report(out, grid, summarise(rows), [])
    write_html(out, [("", out)], report.read_text())
    return rows


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("grid")
    _build(out)
    return out


def _failed(rows: list[dict[str, str]]) -> int:
    """The index of the trial that escaped after a contact."""
    return next(
        i for i, r in enumerate(rows) if r["outcome"] == "escaped" and int(r["collisions"]) > 0
    )


def test_grid_has_a_contact_and_an_escape(folder):
    rows = read_trials(folder / "trials.csv")
    assert len(rows) == 4
    assert {r["outcome"] for r in rows} == {"escaped", "captured"}
    assert _failed(rows) >= 0


def test_every_trial_recorded_with_its_row(folder):
    rows = read_trials(folder / "trials.csv")
    files = sorted((folder / RECORD_DIR).iterdir())
    assert len(files) == len(rows)
    for row in rows:
        rec = load(folder / RECORD_DIR / record_name(row))
        steps = int(row["steps"])
        assert rec["positions"].shape == (steps + 1, 3, 2)
        assert rec["metrics"].shape == (steps + 1, 4)
        assert float(rec["metrics"][:, 2].min()) == pytest.approx(
            float(row["min_obstacle_distance"]), abs=1e-5
        )
        kinds = rec["contacts"][:, 1]
        pursuer_kinds = np.isin(kinds, [0, 1, 3])  # pursuer_obstacle, _pursuer, _evader
        assert int(pursuer_kinds.sum()) == int(row["collisions"])
        for step, _, a, b in rec["contacts"]:
            assert 1 <= step <= steps and 0 <= a < 3 and -1 <= b < 3
        meta = json.loads(str(rec["meta"]))
        assert meta["seed"] == int(row["seed"]) and meta["outcome"] == row["outcome"]
        if row["outcome"] == "captured":
            assert float(rec["evader_capture_time"][0]) == pytest.approx(float(row["capture_time"]))


def test_no_record_and_resume(tmp_path):
    from eval.cli import main

    off = tmp_path / "off"
    args = ["--scenario", "open", "--pursuers", "2", "--methods", "direct", "--evaders",
            "random", "--trials", "2", "--workers", "1", "--quiet", "--no-figures"]  # fmt: skip
    assert main([*args, "--out", str(off), "--no-record"]) == 0
    assert not (off / RECORD_DIR).exists()
    data = page_data([("", off)])
    assert data["replays"] == [None, None]

    on = tmp_path / "on"
    grid = Grid(["direct"], ["random"], ["open"], [2], trials=3)
    seen = []

    def stop(row):
        seen.append(row)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_grid(grid, on, workers=1, progress=False, on_row=stop)
    assert len(list((on / RECORD_DIR).glob("*.npz"))) == 2
    rows = run_grid(grid, on, workers=1, resume=True, progress=False)
    assert len(rows) == 3
    assert sorted(p.name for p in (on / RECORD_DIR).glob("*.npz")) == sorted(
        record_name(r) for r in rows
    )
    run_grid(grid, on, workers=1, overwrite=True, progress=False)
    assert len(list((on / RECORD_DIR).glob("*.npz"))) == 3


def test_open_shows_the_page(tmp_path, monkeypatch):
    import webbrowser

    from eval.cli import main

    opened = []
    monkeypatch.setattr(webbrowser, "open", lambda url: opened.append(url) or True)
    out = tmp_path / "g"
    assert main(["--scenario", "open", "--pursuers", "2", "--methods", "direct", "--evaders",
                 "random", "--trials", "1", "--workers", "1", "--quiet", "--no-figures",
                 "--out", str(out), "--open"]) == 0  # fmt: skip
    assert opened == [(out / "report.html").resolve().as_uri()]


def test_bad_input_still_renders(folder, tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(folder, bad)
    rows = read_trials(bad / "trials.csv")
    (bad / RECORD_DIR / record_name(rows[0])).unlink()
    (bad / RECORD_DIR / record_name(rows[1])).write_bytes(b"PK\x03\x04 not a zip at all")
    text = (bad / "trials.csv").read_text()
    (bad / "trials.csv").write_text(text[: len(text) - 25])  # the last row cut mid-line
    assert html_main([str(bad)]) == 0
    data = page_data([("", bad)])
    assert len(data["trials"]) == 3 and data["grids"][0]["skipped"] == 1
    assert data["replays"][0] is None and data["replays"][1] is None
    assert data["replays"][2] is not None
    page = (bad / "report.html").read_text()
    assert '"skipped":1' in page


def test_page_is_self_contained(folder):
    page = (folder / "report.html").read_text()
    assert page.count("<script") == 2  # the data block and the inline script
    for remote in ("http://", "https://", 'src="//', "<link"):
        assert remote not in page.replace("http://www.w3.org", "")
    assert "Pursuit-evasion trial grid" in page


# ---------------------------------------------------------------------- in Chromium
@pytest.fixture(scope="module")
def browser():
    if not CHROMIUM.exists():
        pytest.skip("Chromium is not installed (/usr/bin/chromium): apt-get install chromium, "
                    "or make test-full")  # fmt: skip
    sync_api = pytest.importorskip(
        "playwright.sync_api", reason="playwright is not installed: pip install -e '.[dev]'"
    )
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        yield b
        b.close()


def _open(browser, path: Path):
    page = browser.new_page(viewport={"width": 1280, "height": 900}, device_scale_factor=1)
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(path.resolve().as_uri())
    page.wait_for_selector("#trials tbody tr")
    return page, errors


def _blob_centre(img: np.ndarray, at: np.ndarray, others: np.ndarray, rgb: tuple, reach: int):
    """The centre of the pixels of colour ``rgb`` within ``reach`` px of ``at`` (x, y).

    Only pixels nearer ``at`` than any of ``others`` (the other robots) count: two robots
    drawn touching each keep their own half.
    """
    h, w, _ = img.shape
    x, y = at
    x0, x1 = max(0, int(x) - reach), min(w, int(x) + reach + 1)
    y0, y1 = max(0, int(y) - reach), min(h, int(y) + reach + 1)
    win = img[y0:y1, x0:x1, :3].astype(int)
    hit = np.all(np.abs(win - np.array(rgb)) <= 12, axis=2)
    gy, gx = np.mgrid[y0:y1, x0:x1]
    own = np.hypot(gx - x, gy - y)
    for o in others:
        hit &= own <= np.hypot(gx - o[0], gy - o[1])
    ys, xs = np.nonzero(hit)
    xs, ys = xs + 0.5, ys + 0.5  # pixel centres
    assert len(xs) >= 10, f"no robot of colour {rgb} near ({x:.1f}, {y:.1f})"
    return x0 + xs.mean(), y0 + ys.mean()


def _check_final_frame(page, rec: dict, tmp_path: Path) -> None:
    """Scrub the open replay to its last frame; each robot is drawn at its last position."""
    from PIL import Image

    last = page.evaluate(
        "() => { const s = document.getElementById('scrub'); s.value = s.max;"
        " s.dispatchEvent(new Event('input')); return Number(s.max); }"
    )
    assert int(page.input_value("#scrub")) == last
    box = page.evaluate(
        "() => { const c = document.getElementById('world'); const b = c.getBoundingClientRect();"
        " return {x: b.left + c.clientLeft, y: b.top + c.clientTop,"
        " k: c.clientWidth / c.width, t: JSON.parse(c.dataset.transform)}; }"
    )
    shot = tmp_path / "replay.png"
    page.screenshot(path=str(shot))
    img = np.asarray(Image.open(shot).convert("RGB"))
    final = rec["positions"][-1].astype(float)
    n = int(rec["n_pursuers"])
    t = box["t"]
    pix = np.stack(
        [box["x"] + box["k"] * (t["ox"] + t["s"] * final[:, 0]),
         box["y"] + box["k"] * (t["oy"] - t["s"] * final[:, 1])], axis=1,
    )  # fmt: skip
    for k in range(len(final)):
        rgb = PURSUER_RGB if k < n else EVADER_RGB
        reach = int(max(4, float(rec["radius"][k]) * t["s"]) * box["k"]) + 2
        cx, cy = _blob_centre(img, pix[k], np.delete(pix, k, axis=0), rgb, reach)
        assert abs(cx - pix[k, 0]) <= 2.5 and abs(cy - pix[k, 1]) <= 2.5, (k, (cx, cy), pix[k])


def test_report_in_chromium(folder, browser, tmp_path):
    rows = read_trials(folder / "trials.csv")
    page, errors = _open(browser, folder / "report.html")
    assert page.locator("#trials tbody tr").count() == len(rows)
    assert "4 of 4 trials" in page.locator("#count").inner_text()

    page.fill('#trials input[data-c="outcome"]', "escaped")  # filter
    escaped = sum(r["outcome"] == "escaped" for r in rows)
    assert page.locator("#trials tbody tr").count() == escaped
    page.fill('#trials input[data-c="outcome"]', "")
    page.click('#trials th[data-c="seed"]')  # sort by seed, descending on a second click
    page.click('#trials th[data-c="seed"]')
    seeds = page.locator("#trials tbody td.seed").all_inner_texts()
    assert seeds == sorted(seeds, reverse=True)

    i = _failed(rows)
    page.click(f'#trials tbody tr[data-i="{i}"]')
    page.wait_for_selector("#world")
    page.wait_for_timeout(400)
    v1 = int(page.input_value("#scrub"))
    page.wait_for_timeout(600)
    v2 = int(page.input_value("#scrub"))
    assert 0 < v1 < v2, "the replay plays and the scrubber moves"
    assert "contact" in page.locator("#replay .side").inner_text()
    assert page.locator("#replay .timeline .contact").count() >= 1

    page.click("#play")  # pause
    _check_final_frame(page, load(folder / RECORD_DIR / record_name(rows[i])), tmp_path)

    assert "--seed " + rows[i]["seed"] in page.locator("#cmd").inner_text()
    page.click("#close")
    short = min(range(len(rows)), key=lambda k: int(rows[k]["steps"]))  # quick to rerun
    page.click(f'#trials tbody tr[data-i="{short}"]')
    page.wait_for_selector("#world")
    cmd = page.locator("#cmd").inner_text()
    assert f"--evader {rows[short]['evader']} " in cmd and cmd.endswith(
        f"--seed {rows[short]['seed']}"
    )
    assert errors == []
    page.close()

    # the page's command reruns the trial alone: the same outcome at the same time
    argv = shlex.split(cmd)
    assert argv[0] == "pursuit-demo"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert demo.main([*argv[1:], "--save", str(tmp_path / "trial.gif")]) == 0
    out = buf.getvalue()
    assert f"outcome={rows[short]['outcome']} " in out
    assert f"time={float(rows[short]['steps']) * 0.24:.2f} s" in out


def test_no_recording_in_chromium(folder, browser, tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(folder, bad)
    rows = read_trials(bad / "trials.csv")
    (bad / RECORD_DIR / record_name(rows[0])).unlink()
    assert html_main([str(bad)]) == 0
    page, errors = _open(browser, bad / "report.html")
    assert page.locator("#trials td.norec").count() == 1
    page.click('#trials tbody tr[data-i="0"]')
    assert "no recording" in page.locator("#replay").inner_text()
    assert "--seed" in page.locator("#cmd").inner_text()
    assert errors == []
    page.close()


def test_several_evaders_limited_views_and_dynamics_in_chromium(browser, tmp_path):
    """Two evaders, limited views, moving obstacles, double-integrator pursuers."""
    grid = Grid(["becbvc"], ["gp"], ["dynamic"], [4], trials=1,
                env={"n_evaders": 2, "limited_views": True, "dynamics": "double"})  # fmt: skip
    out = tmp_path / "g"
    rows = run_grid(grid, out, workers=1, progress=False)
    write_html(out, [("", out)], "# several evaders\n")
    rec = load(out / RECORD_DIR / record_name(rows[0]))
    assert rec["positions"].shape[1] == 6 and rec["mover_vertices"].size > 0
    assert set(rec["dynamics"][:4]) == {"double"} and bool(rec["limited_views"])
    page, errors = _open(browser, out / "report.html")
    page.click('#trials tbody tr[data-i="0"]')
    page.wait_for_selector("#world")
    side = page.locator("#replay .side").inner_text()
    assert "2 evader(s)" in side and "double" in side and "limited views" in side
    page.click("#play")
    _check_final_frame(page, rec, tmp_path)
    assert errors == []
    page.close()


def test_thousands_of_trials_page_through(folder, browser, tmp_path):
    import csv

    big = tmp_path / "big"
    (big / RECORD_DIR).mkdir(parents=True)
    shutil.copy(folder / "grid.json", big / "grid.json")
    rows = read_trials(folder / "trials.csv")
    with (big / "trials.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, list(rows[0]), lineterminator="\n")
        w.writeheader()
        for k in range(1200):  # every trial 300 times, under new seeds
            row = dict(rows[k % len(rows)], seed=str(k))
            w.writerow(row)
            shutil.copy(folder / RECORD_DIR / record_name(rows[k % len(rows)]),
                        big / RECORD_DIR / record_name(row))  # fmt: skip
    assert html_main([str(big)]) == 0
    page, errors = _open(browser, big / "report.html")
    assert page.locator("#count").inner_text() == "1200 of 1200 trials"
    assert page.locator("#trials tbody tr").count() == 250
    assert "page 1 of 5" in page.locator("#pageno").inner_text()
    page.click("#next")
    assert "page 2 of 5" in page.locator("#pageno").inner_text()
    assert page.locator("#trials tbody tr").first.get_attribute("data-i") == "250"
    page.fill('#trials input[data-c="seed"]', "=1199")
    assert page.locator("#trials tbody tr").count() == 1
    page.click("#trials tbody tr")
    page.wait_for_selector("#world")
    assert "--seed 1199" in page.locator("#cmd").inner_text()
    assert errors == []
    page.close()
