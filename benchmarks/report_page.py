"""report.html for a large grid: its size, the time to write it and to load it in Chromium.

Usage: ``python benchmarks/report_page.py [--trials 5000] [--base 100]``
(``--quick``: 20 trials from a base of 4, a smoke test; ``--page FILE``: only load an
existing ``report.html`` in Chromium, e.g. ``results/paper/report.html``)

Runs a base grid of ``--base`` recorded trials (Table I's setting: ``two_obstacles``, 3
pursuers, B-ECBVC, every evader), then makes a results folder of ``--trials`` trials by
repeating them under new seeds (each row and its recording copied; the replays are real
ones), writes its ``report.html`` (``eval.html.write_html``) and prints the page's size
and the time that took. Where ``/usr/bin/chromium`` and Playwright are present it loads
the page from disk in headless Chromium and prints the time until the trials table is
ready (every trial counted, its first page drawn), and the time to open a trial's replay.
"""

from __future__ import annotations

import argparse
import csv
import shutil
import tempfile
import time
from pathlib import Path

from eval.grid import COLUMNS, Grid, run_grid
from eval.html import write_html
from eval.record import RECORD_DIR, record_name

CHROMIUM = Path("/usr/bin/chromium")


def _grow(base: Path, out: Path, n: int) -> int:
    """``out``: ``n`` trials repeating ``base``'s under new seeds. Returns the rows written."""
    with (base / "trials.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    (out / RECORD_DIR).mkdir(parents=True)
    shutil.copy(base / "grid.json", out / "grid.json")
    with (out / "trials.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, COLUMNS, lineterminator="\n")
        w.writeheader()
        for k in range(n):
            row = dict(rows[k % len(rows)])
            src = base / RECORD_DIR / record_name(row)
            row["seed"] = str(k)
            w.writerow(row)
            shutil.copy(src, out / RECORD_DIR / record_name(row))
    return n


def _load_in_chromium(page_path: Path) -> tuple[float, float] | None:
    """Seconds until the table is ready, and to open the first replay (or None)."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        return None
    if not CHROMIUM.exists():
        return None
    args = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync"]  # fmt: skip
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=args)
        page = b.new_page(viewport={"width": 1280, "height": 900})
        t0 = time.perf_counter()
        page.goto(page_path.resolve().as_uri())
        page.wait_for_function(
            "() => { const c = document.getElementById('count');"
            " return c && /^(\\d+) of \\1 trials$/.test(c.textContent); }"
        )
        loaded = time.perf_counter() - t0
        t0 = time.perf_counter()
        page.click('#trials tbody tr[data-i="0"]')
        page.wait_for_selector("#world")
        opened = time.perf_counter() - t0
        b.close()
    return loaded, opened


def main() -> None:
    """Run the measurement and print it."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=5000)
    ap.add_argument("--base", type=int, default=100, help="trials actually run")
    ap.add_argument("--quick", action="store_true", help="20 trials from a base of 4")
    ap.add_argument("--page", default=None, help="only time loading this report.html")
    args = ap.parse_args()
    if args.page is not None:
        page = Path(args.page)
        timing = _load_in_chromium(page)
        size = page.stat().st_size / 1e6
        if timing is None:
            raise SystemExit("Chromium or Playwright not installed: no load time")
        print(f"{page} ({size:.1f} MB): the trials table ready after {timing[0]:.2f} s, "
              f"a replay opened in {timing[1]:.2f} s")  # fmt: skip
        return
    if args.quick:
        args.trials, args.base = 20, 4
    evaders = ["random", "gp", "mcp", "pfp"]
    grid = Grid(["becbvc"], evaders, ["two_obstacles"], [3],
                trials=max(1, args.base // len(evaders)))  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "base"
        run_grid(grid, base, progress=False)
        out = Path(tmp) / "big"
        _grow(base, out, args.trials)
        t0 = time.perf_counter()
        page = write_html(out, [("", out)], f"# {args.trials} trials\n")
        written = time.perf_counter() - t0
        mb = page.stat().st_size / 1e6
        print(f"{args.trials} trials: report.html {mb:.1f} MB ({mb / args.trials * 1e6 / 1e3:.2f} "
              f"kB per trial), written in {written:.1f} s")  # fmt: skip
        timing = _load_in_chromium(page)
        if timing is None:
            print("Chromium or Playwright not installed: no load time")
        else:
            print(f"Chromium: the trials table ready after {timing[0]:.2f} s, "
                  f"a replay opened in {timing[1]:.2f} s")  # fmt: skip


if __name__ == "__main__":
    main()
