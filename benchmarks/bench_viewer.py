"""Exports and the HTML viewer at scale: file sizes, export times, page open and frame times.

A large plan is made for real (``solve`` on the bundled city: by default 1,000 UAVs,
5,000 packages, 20 depots, CABPS: 9,930 legs) next to the default plan of the
README (10 UAVs, 100 packages) as the baseline in the same process. For each: the plan
file, every export (median of ``--runs``), the HTML page (size, time to write), and in
Debian's Chromium (Playwright, headless) the time from navigation to a drawn page and
the time to draw one frame (all UAVs moved and redrawn) over 60 time steps.

    python benchmarks/bench_viewer.py [--uavs 1000 --packages 5000] [--runs 3]
        [--plan big.json]   # reuse a plan file instead of planning

Writes ``benchmarks/results/viewer.md``.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

from _machine import cpu_model, nproc

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from uavhitch.export import FORMATS, export_plan  # noqa: E402
from uavhitch.plan import Plan, read_plan, write_plan  # noqa: E402
from uavhitch.viewer import write_view  # noqa: E402

_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


def make_plan(n_uavs: int, n_packages: int, n_depots: int) -> tuple[Plan, float]:
    from uavhitch.scenario import UavParams, build_network, make_scenario
    from uavhitch.solver import solve

    t0 = time.perf_counter()
    net = build_network("coquimbo", n_interchanges=60, n_routes=60, seed=0)
    scenario = make_scenario(
        net,
        n_depots=n_depots,
        n_packages=n_packages,
        n_uavs=n_uavs,
        uav=UavParams(speed=15.0, flight_budget=600.0),
        seed=0,
    )
    plan = solve(scenario, planner="cabps").plan
    return plan, time.perf_counter() - t0


def median_time(fn, runs: int) -> float:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


_PLAY = """() => new Promise(done => {
  // play for 2 s (the page's own play button, x60) and time every animation frame
  const raf = window.requestAnimationFrame.bind(window), gaps = [];
  let last = null;
  window.requestAnimationFrame = cb => raf(now => {
    if (last !== null) gaps.push(now - last);
    last = now;
    cb(now);
  });
  document.getElementById('play').click();
  setTimeout(() => {
    document.getElementById('play').click();
    gaps.sort((a, b) => a - b);
    done(gaps[gaps.length >> 1]);
  }, 2000);
})"""


def browser_times(page_path: Path, runs: int) -> tuple[float, float, float, float] | None:
    """(median open s, median frame ms, max frame ms, median ms between animation
    frames while playing) in headless Chromium, or None without a browser."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        return None
    chromium = shutil.which("chromium") or "/usr/bin/chromium"
    if not Path(chromium).exists():
        return None
    opens, frames, gaps = [], [], []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=_ARGS)
        for _ in range(runs):
            page = browser.new_page(viewport={"width": 1400, "height": 860})
            t0 = time.perf_counter()
            page.goto(page_path.as_uri())
            page.wait_for_function("window.uavhitchView && window.uavhitchView.ready")
            opens.append(time.perf_counter() - t0)
            per_frame = page.evaluate(
                """() => {
                  const v = window.uavhitchView, end = Number(document.getElementById('time').max);
                  const out = [];
                  for (let k = 0; k < 60; k++) {
                    const t0 = performance.now();
                    v.setTime(end * (k + 0.5) / 60);
                    out.push(performance.now() - t0);
                  }
                  return out;
                }"""
            )
            frames.extend(per_frame)
            gaps.append(page.evaluate(_PLAY))
            page.close()
        browser.close()
    return statistics.median(opens), statistics.median(frames), max(frames), statistics.median(gaps)


def measure(name: str, plan: Plan, folder: Path, runs: int) -> dict[str, object]:
    row: dict[str, object] = {"name": name}
    row["uavs"] = len(plan.uavs)
    row["legs"] = sum(len(s.legs) for _, s in plan.subtasks())
    path = folder / f"{name}.json"
    write_plan(plan, path)
    row["plan_kb"] = path.stat().st_size / 1024
    for fmt in FORMATS:
        out = folder / f"{name}{FORMATS[fmt]}"
        row[f"{fmt}_s"] = median_time(lambda f=fmt, o=out: export_plan(plan, f, o), runs)
        row[f"{fmt}_kb"] = out.stat().st_size / 1024
    html = folder / f"{name}.html"
    row["view_s"] = median_time(lambda: write_view(plan, html), runs)
    row["view_kb"] = html.stat().st_size / 1024
    times = browser_times(html, runs)
    row["open_s"], row["frame_ms"], row["frame_max_ms"], row["play_ms"] = (
        times if times else (None,) * 4
    )
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--uavs", type=int, default=1000)
    ap.add_argument("--packages", type=int, default=5000)
    ap.add_argument("--depots", type=int, default=20)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--plan", type=Path, help="use this plan file as the large plan")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "viewer.md")
    args = ap.parse_args()
    base, base_s = make_plan(10, 100, 5)
    if args.plan is not None:
        big, big_s = read_plan(args.plan), float("nan")
    else:
        big, big_s = make_plan(args.uavs, args.packages, args.depots)
    with tempfile.TemporaryDirectory() as tmp:
        rows = [
            measure("default", base, Path(tmp), args.runs),
            measure("large", big, Path(tmp), args.runs),
        ]
    lines = [
        "# Exports and viewer — `python benchmarks/bench_viewer.py`",
        "",
        f"Machine: {cpu_model()}, {nproc()} cores, Python {sys.version.split()[0]}; "
        f"medians of {args.runs} runs; planning took {base_s:.1f} s (default) and "
        f"{big_s:.1f} s (large).",
        "",
        "| plan | UAVs | legs | plan KB | view KB | write view s | open s | draw ms (med / max) "
        "| playing: ms per frame |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        open_s = f"{r['open_s']:.2f}" if r["open_s"] is not None else "n/a"
        frame = (
            f"{r['frame_ms']:.1f} / {r['frame_max_ms']:.1f}" if r["frame_ms"] is not None else "n/a"
        )
        play = f"{r['play_ms']:.1f}" if r["play_ms"] is not None else "n/a"
        lines.append(
            f"| {r['name']} | {r['uavs']:,} | {r['legs']:,} | {r['plan_kb']:,.0f} | "
            f"{r['view_kb']:,.0f} | {r['view_s']:.2f} | {open_s} | {frame} | {play} |"
        )
    lines += ["", "| plan | " + " | ".join(f"{f} s (KB)" for f in FORMATS) + " |"]
    lines.append("|---|" + "---:|" * len(FORMATS))
    for r in rows:
        cells = [f"{r[f + '_s']:.2f} ({r[f + '_kb']:,.0f})" for f in FORMATS]
        lines.append(f"| {r['name']} | " + " | ".join(cells) + " |")
    big_row, small = rows[1], rows[0]
    lines += [
        "",
        f"Ratios large / default: legs {big_row['legs'] / small['legs']:.0f}×, view file "
        f"{big_row['view_kb'] / small['view_kb']:.1f}×, geojson export "
        f"{big_row['geojson_s'] / small['geojson_s']:.1f}×.",
    ]
    text = "\n".join(lines) + "\n"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
