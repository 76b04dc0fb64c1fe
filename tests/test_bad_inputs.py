"""The catalogue of bad inputs (issue 14): each one a clear error, nothing else.

Every case runs the real command line in-process (``uavhitch.cli.main``) or the real
library function, in a folder holding valid and broken input files, and asserts:

- the exit code (2 for bad input, 1 for a plan that breaks a rule) or the exception
  type (only ``uavhitch.errors`` types);
- a message that names the problem (a fragment of it);
- no traceback;
- no input file changed and no output written, not even partly (the folder is
  byte-for-byte as before).

Cases from the audit of issue 14 are marked "audit" in their id.
"""

from __future__ import annotations

import json
import math
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np
import pytest

from uavhitch.cli import main
from uavhitch.errors import InvalidInputError, PlanInvalidError, UavHitchError

ROOT = Path(__file__).resolve().parents[1]
PLANS = ROOT / "tests" / "data" / "plans"
EXAMPLES = ROOT / "examples"


# ----------------------------------------------------------------- input files


def _grid(spacing: float = 200.0, n: int = 6) -> nx.MultiDiGraph:
    g = nx.MultiDiGraph(crs="EPSG:32719")
    for i in range(n):
        for j in range(n):
            g.add_node(i * n + j, x=1000.0 + i * spacing, y=2000.0 + j * spacing)
    for i in range(n):
        for j in range(n):
            for di, dj in ((1, 0), (0, 1)):
                if i + di < n and j + dj < n:
                    a, b = i * n + j, (i + di) * n + (j + dj)
                    for u, v in ((a, b), (b, a)):
                        g.add_edge(u, v, length=spacing, travel_time=spacing / 10.0)
    return g


def _write_graphml(g: nx.MultiDiGraph, path: Path) -> None:
    nx.write_graphml(g, path)


def _files(folder: Path) -> None:
    """Every input the cases read, valid or broken."""
    shutil.copy(EXAMPLES / "coquimbo.toml", folder / "s.toml")
    shutil.copy(EXAMPLES / "coquimbo_packages.csv", folder / "coquimbo_packages.csv")
    shutil.copy(PLANS / "format-example.json", folder / "plan.json")
    (folder / "dir").mkdir()
    (folder / "file").write_text("a file, not a folder\n")
    (folder / "bin.toml").write_bytes(bytes(range(256)))
    (folder / "syntax.toml").write_text("[network\ncity = 'coquimbo'\n")
    text = (EXAMPLES / "coquimbo.toml").read_text()
    (folder / "unknown-key.toml").write_text(text + "\ncolour = 'red'\n")
    (folder / "neg-speed.toml").write_text(text.replace("speed = 15.0", "speed = -15.0"))
    (folder / "cap0.toml").write_text(text.replace("capacity = 1", "capacity = 0"))
    (folder / "routes.toml").write_text(text.replace("n_routes = 60", "n_routes = 100000"))
    # release times (issue 13): a CSV column with bad cells, a bad list, clock times
    rows = (EXAMPLES / "coquimbo_packages.csv").read_text().splitlines()
    cells = ["0", "nan", "-5", "soon", "", "08:30"] + ["60"] * (len(rows) - 7)
    bad_csv = [rows[0] + ",release"] + [f"{r},{c}" for r, c in zip(rows[1:], cells, strict=True)]
    (folder / "release-bad.csv").write_text("\n".join(bad_csv) + "\n")
    (folder / "release-csv.toml").write_text(
        text.replace("coquimbo_packages.csv", "release-bad.csv")
    )
    (folder / "release-list.toml").write_text(
        text.replace("max_snap_m = 300.0", "max_snap_m = 300.0\nrelease = [0, 1]")
    )
    good_release = ", ".join(str(60 * k) for k in range(len(rows) - 1))
    (folder / "release-good.toml").write_text(
        text.replace("max_snap_m = 300.0", f"max_snap_m = 300.0\nrelease = [{good_release}]")
    )
    (folder / "release-day-start.toml").write_text(
        text.replace("max_snap_m = 300.0", 'max_snap_m = 300.0\nday_start = "8am"\nrelease = [0]')
    )
    good = _grid()
    _write_graphml(good, folder / "g.graphml")
    # a duplicated node id (networkx would merge it without a word)
    gml = (folder / "g.graphml").read_text()
    first = gml.index("<node ")
    end = gml.index("</node>", first) + len("</node>")
    (folder / "dup.graphml").write_text(gml[:end] + gml[first:end] + gml[end:])
    one = _grid()
    for _, d in one.nodes(data=True):
        d["x"], d["y"] = 500.0, 500.0
    _write_graphml(one, folder / "onepoint.graphml")
    huge = _grid()
    for _, d in huge.nodes(data=True):
        d["x"], d["y"] = d["x"] * 1e300, d["y"] * 1e300
    _write_graphml(huge, folder / "huge.graphml")
    stretched = _grid()
    for *_, d in stretched.edges(data=True):
        d["length"] = d["length"] * 1e5
    _write_graphml(stretched, folder / "stretched.graphml")
    _write_graphml(nx.MultiDiGraph(), folder / "empty.graphml")
    (folder / "garbage.graphml").write_text("<graphml><graph><node id='1'>")
    (folder / "garbage.osm").write_text("<osm><node id='1' lat='x'")
    plan = json.loads((PLANS / "format-example.json").read_text())
    for name, key, value in (
        ("rides", "rides", 7),
        ("payment", "expected_payment", 99.0),
        ("delivery", "mean_delivery_time", 1.0),
        ("makespan", "makespan", 1.0),
        ("unknown-metric", "speedup", 2.0),
    ):
        bad = json.loads(json.dumps(plan))
        for node in bad["nodes"].values():  # the per-hitch payment the metric sums
            if node["kind"] == "interchange":
                node["payment"] = 1.5
        bad["metrics"][key] = value
        (folder / f"tampered-{name}.json").write_text(json.dumps(bad))
    (folder / "notjson.json").write_text("{not json")
    (folder / "binary.json").write_bytes(b"\xff\xfe\x00garbage")
    (folder / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    (folder / "array.json").write_text("[1, 2]")
    (folder / "otherformat.json").write_text('{"format": "geojson"}')
    (folder / "longint.json").write_text(
        '{"format": "uavhitch-plan", "version": 1' + "0" * 5000 + "}"
    )


def _snapshot(folder: Path) -> dict[str, bytes | None]:
    return {
        str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None)
        for p in sorted(folder.rglob("*"))
    }


@pytest.fixture
def workdir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    _files(tmp_path)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own errors
        code = int(exc.code) if isinstance(exc.code, int) else 2
    out, err = capsys.readouterr()
    return code, out, err


# ------------------------------------------------------------------ CLI cases

#: (id, argv, exit code, a fragment of the message)
CLI: list[tuple[str, list[str], int, str]] = [
    # plan: sizes and ranges
    ("plan-packages-0", ["plan", "--packages", "0"], 2, "--packages must be >= 1"),
    ("plan-packages-negative", ["plan", "--packages", "-5"], 2, "--packages must be >= 1"),
    (
        "audit-plan-packages-1e12",
        ["plan", "--packages", "1000000000000"],
        2,
        "on the plan path",
    ),
    ("plan-packages-not-int", ["plan", "--packages", "1e12"], 2, "invalid int value"),
    ("plan-packages-words", ["plan", "--packages", "many"], 2, "invalid int value"),
    ("plan-uavs-0", ["plan", "--uavs", "0"], 2, "--uavs must be >= 1"),
    ("plan-uavs-1e12", ["plan", "--uavs", "1000000000000"], 2, "--uavs must be <= 100,000"),
    ("plan-depots-0", ["plan", "--depots", "0"], 2, "--depots must be >= 1"),
    ("plan-depots-1e8", ["plan", "--depots", "100000000"], 2, "100,000,000 depots"),
    ("plan-depots-more-than-nodes", ["plan", "--depots", "5000"], 2, "n_depots"),
    ("plan-interchanges-0", ["plan", "--interchanges", "0"], 2, "--interchanges must be >= 1"),
    ("plan-interchanges-1e9", ["plan", "--interchanges", "1000000000"], 2, "n_interchanges"),
    ("plan-routes-negative", ["plan", "--routes", "-1"], 2, "--routes must be >= 0"),
    ("audit-plan-routes-1e5", ["plan", "--routes", "100000"], 2, "--routes must be <= 5,000"),
    ("audit-plan-routes-1e8", ["plan", "--routes", "100000000"], 2, "grows about quadratically"),
    ("plan-speed-0", ["plan", "--speed", "0"], 2, "--speed must be > 0"),
    ("plan-speed-negative", ["plan", "--speed", "-3"], 2, "--speed must be > 0"),
    ("plan-speed-nan", ["plan", "--speed", "nan"], 2, "--speed must be a finite number"),
    ("plan-speed-inf", ["plan", "--speed", "inf"], 2, "--speed must be a finite number"),
    ("plan-speed-1e300", ["plan", "--speed", "1e300"], 2, "no UAV flies faster"),
    ("plan-speed-words", ["plan", "--speed", "fast"], 2, "invalid float value"),
    ("plan-budget-0", ["plan", "--flight-budget", "0"], 2, "--flight-budget must be > 0"),
    ("plan-budget-negative", ["plan", "--flight-budget", "-600"], 2, "--flight-budget must be > 0"),
    ("plan-budget-1e300", ["plan", "--flight-budget", "1e300"], 2, "11.6 days"),
    ("plan-budget-nan", ["plan", "--flight-budget", "nan"], 2, "finite number"),
    ("plan-capacity-0", ["plan", "--capacity", "0"], 2, "--capacity must be >= 1"),
    ("plan-capacity-negative", ["plan", "--capacity", "-2"], 2, "--capacity must be >= 1"),
    ("plan-capacity-huge", ["plan", "--capacity", "10000000000000"], 2, "--capacity must be <="),
    ("plan-seed-negative", ["plan", "--seed", "-1"], 2, "--seed must be >= 0"),
    ("plan-seed-2e23", ["plan", "--seed", "200000000000000000000000"], 2, "64-bit integers"),
    ("plan-seed-float", ["plan", "--seed", "1.5"], 2, "invalid int value"),
    ("plan-simulate-negative", ["plan", "--simulate", "-1"], 2, "--simulate must be >= 0"),
    (
        "plan-improve-rounds-negative",
        ["plan", "--improve-rounds", "-1"],
        2,
        "--improve-rounds must be >= 0",
    ),
    (
        "plan-improve-rounds-huge",
        ["plan", "--improve-rounds", "10000000"],
        2,
        "--improve-rounds must be <= 1,000,000",
    ),
    ("plan-improve-rounds-float", ["plan", "--improve-rounds", "2.5"], 2, "invalid int value"),
    ("plan-improve-seconds-0", ["plan", "--improve-seconds", "0"], 2, "must be > 0"),
    ("plan-improve-seconds-nan", ["plan", "--improve-seconds", "nan"], 2, "finite number"),
    ("plan-improve-seconds-inf", ["plan", "--improve-seconds", "inf"], 2, "finite number"),
    ("plan-improve-seconds-1e9", ["plan", "--improve-seconds", "1e9"], 2, "<= 86400 (a day)"),
    ("plan-improve-ride-cp-neg", ["plan", "--improve-ride-cp", "-1"], 2, "must be >= 0"),
    ("plan-improve-ride-cp-nan", ["plan", "--improve-ride-cp", "nan"], 2, "finite number"),
    ("plan-improve-ride-lns-neg", ["plan", "--improve-ride-lns", "-1"], 2, "must be >= 0"),
    ("plan-improve-ride-lns-inf", ["plan", "--improve-ride-lns", "inf"], 2, "finite number"),
    (
        "audit-plan-simulate-1e12",
        ["plan", "--simulate", "1000000000000"],
        2,
        "--simulate must be <= 10,000",
    ),
    ("plan-planner-unknown", ["plan", "--planner", "astar"], 2, "unknown planner 'astar'"),
    (
        "plan-allocation-unknown",
        [
            "plan",
            "--allocation",
            "greedy",
            "--packages",
            "5",
            "--routes",
            "2",
            "--interchanges",
            "5",
        ],
        2,
        "greedy",
    ),
    ("plan-estimate-unknown", ["plan", "--estimate", "guess"], 2, "invalid choice: 'guess'"),
    ("plan-budget-mode-unknown", ["plan", "--budget-mode", "both"], 2, "invalid choice: 'both'"),
    ("plan-city-unknown", ["plan", "--city", "atlantis"], 2, "invalid choice: 'atlantis'"),
    (
        "plan-two-sources",
        ["plan", "--city", "coquimbo", "--graphml", "g.graphml"],
        2,
        "not allowed with argument",
    ),
    ("plan-unknown-option", ["plan", "--colour", "red"], 2, "unrecognized arguments"),
    (
        "plan-gtfs-with-scenario",
        ["plan", "--scenario", "s.toml", "--gtfs", "x.zip"],
        2,
        "cannot be combined with --scenario",
    ),
    ("plan-policy-unknown", ["plan", "--simulate", "2", "--policy", "psychic"], 2, "psychic"),
    (
        "audit-plan-cbs-100-uavs",
        ["plan", "--planner", "cbs", "--uavs", "100", "--packages", "200"],
        2,
        "use --planner cabps",
    ),
    (
        "audit-plan-dense-transit",
        ["plan", "--interchanges", "1226", "--routes", "2000", "--packages", "500"],
        2,
        "Layer 1's passage-time estimate would take minutes",
    ),
    # plan: input files
    (
        "plan-graphml-missing",
        ["plan", "--graphml", "missing.graphml"],
        2,
        "missing.graphml: no such file",
    ),
    ("plan-graphml-dir", ["plan", "--graphml", "dir"], 2, "is a directory, not a file"),
    ("plan-scenario-missing", ["plan", "--scenario", "missing.toml"], 2, "no such file"),
    ("plan-scenario-dir", ["plan", "--scenario", "dir"], 2, "is a directory, not a file"),
    ("plan-scenario-binary", ["plan", "--scenario", "bin.toml"], 2, "not a UTF-8 text file"),
    ("plan-scenario-syntax", ["plan", "--scenario", "syntax.toml"], 2, "syntax.toml"),
    ("plan-scenario-unknown-key", ["plan", "--scenario", "unknown-key.toml"], 2, "colour"),
    ("plan-scenario-negative-speed", ["plan", "--scenario", "neg-speed.toml"], 2, "uav.speed"),
    ("plan-scenario-capacity-0", ["plan", "--scenario", "cap0.toml"], 2, "capacity"),
    (
        "plan-release-csv-cells",
        ["plan", "--scenario", "release-csv.toml", "--online"],
        2,
        "release-bad.csv: row 3, column 'release': must be a finite number of seconds",
    ),
    (
        "plan-release-csv-clock-without-day-start",
        ["plan", "--scenario", "release-csv.toml"],
        2,
        "row 7, column 'release': clock time '08:30' needs packages.day_start",
    ),
    (
        "plan-release-list-length",
        ["plan", "--scenario", "release-list.toml", "--online"],
        2,
        "packages.release: need 20 release times, got 2",
    ),
    (
        "plan-release-day-start",
        ["plan", "--scenario", "release-day-start.toml", "--online"],
        2,
        "packages.day_start: not a clock time HH:MM[:SS]",
    ),
    (
        "plan-release-offline",
        ["plan", "--scenario", "release-good.toml"],
        2,
        "its packages have release times; plan it with --online",
    ),
    (
        "plan-release-and-arrivals",
        ["plan", "--scenario", "release-good.toml", "--online", "--arrivals", "poisson:5"],
        2,
        "the scenario gives its packages' release times; drop --arrivals",
    ),
    (
        "plan-online-no-release",
        ["plan", "--scenario", "s.toml", "--online"],
        2,
        "gives no release times",
    ),
    (
        "audit-plan-scenario-n-routes",
        ["plan", "--scenario", "routes.toml"],
        2,
        "n_routes must be <= 5,000",
    ),
    (
        "audit-plan-graphml-duplicate-id",
        ["plan", "--graphml", "dup.graphml"],
        2,
        "duplicate node id",
    ),
    ("audit-plan-graphml-one-point", ["plan", "--graphml", "onepoint.graphml"], 2, "one point"),
    ("audit-plan-graphml-1e300", ["plan", "--graphml", "huge.graphml"], 2, "absurd coordinates"),
    (
        "plan-graphml-lengths-inconsistent",
        ["plan", "--graphml", "stretched.graphml"],
        2,
        "than the straight-line distance",
    ),
    ("plan-graphml-empty", ["plan", "--graphml", "empty.graphml"], 2, "no nodes"),
    (
        "plan-graphml-garbage",
        ["plan", "--graphml", "garbage.graphml"],
        2,
        "not a readable GraphML file",
    ),
    # plan: outputs refused before any work
    (
        "audit-plan-out-is-scenario",
        ["plan", "--scenario", "s.toml", "--out", "s.toml"],
        2,
        "is also an input",
    ),
    (
        "plan-out-is-scenario-csv",
        ["plan", "--scenario", "s.toml", "--out", "coquimbo_packages.csv"],
        2,
        "is also an input",
    ),
    (
        "audit-plan-out-is-graphml",
        ["plan", "--graphml", "g.graphml", "--out", "g.graphml"],
        2,
        "is also an input",
    ),
    (
        "plan-out-through-dotdot",
        ["plan", "--graphml", "g.graphml", "--out", "dir/../g.graphml"],
        2,
        "is also an input",
    ),
    ("plan-out-dir", ["plan", "--out", "dir"], 2, "is a directory"),
    ("plan-out-under-a-file", ["plan", "--out", "file/plan.json"], 2, "is a file, not a folder"),
    (
        "plan-out-unwritable",
        ["plan", "--out", "/proc/uavhitch-plan.json"],
        2,
        "cannot write in /proc",
    ),
    ("plan-plot-suffix", ["plan", "--plot", "plan.txt"], 2, "unsupported figure format '.txt'"),
    ("plan-plot-no-suffix", ["plan", "--plot", "plan"], 2, "unsupported figure format '(none)'"),
    ("plan-plot-dir", ["plan", "--plot", "dir"], 2, "is a directory"),
    (
        "audit-plan-plot-under-a-file",
        ["plan", "--plot", "file/x.png"],
        2,
        "is a file, not a folder",
    ),
    (
        "plan-plot-same-as-out",
        ["plan", "--out", "same.png", "--plot", "same.png"],
        2,
        "the same file as --out",
    ),
    (
        "plan-plot-is-input",
        ["plan", "--graphml", "g.graphml", "--plot", "g.graphml"],
        2,
        "is also an input",
    ),
    # network
    (
        "network-interchanges-0",
        ["network", "--interchanges", "0"],
        2,
        "--interchanges must be >= 1",
    ),
    ("network-routes-negative", ["network", "--routes", "-4"], 2, "--routes must be >= 0"),
    ("network-routes-1e5", ["network", "--routes", "100000"], 2, "--routes must be <= 5,000"),
    ("network-seed-negative", ["network", "--seed", "-1"], 2, "--seed must be >= 0"),
    ("network-plot-suffix", ["network", "--plot", "n.gif"], 2, "unsupported figure format '.gif'"),
    ("network-plot-dir", ["network", "--plot", "dir"], 2, "is a directory"),
    (
        "network-plot-is-input",
        ["network", "--graphml", "g.graphml", "--plot", "g.graphml"],
        2,
        "is also an input",
    ),
    ("network-graphml-missing", ["network", "--graphml", "nope.graphml"], 2, "no such file"),
    ("network-osm-missing", ["network", "--osm", "nope.osm"], 2, "no such file"),
    (
        "network-graphml-duplicate-id",
        ["network", "--graphml", "dup.graphml"],
        2,
        "duplicate node id",
    ),
    ("network-graphml-one-point", ["network", "--graphml", "onepoint.graphml"], 2, "one point"),
    ("network-graphml-1e300", ["network", "--graphml", "huge.graphml"], 2, "absurd coordinates"),
    (
        "network-graphml-stretched",
        ["network", "--graphml", "stretched.graphml"],
        2,
        "straight-line distance",
    ),
    ("network-osm-garbage", ["network", "--osm", "garbage.osm"], 2, "garbage.osm"),
    ("network-bus-times-unknown", ["network", "--bus-times", "never"], 2, "invalid choice"),
    # pricing
    ("pricing-alpha-0", ["pricing", "--alpha", "0"], 2, "--alpha must be in (0, 1]"),
    ("pricing-alpha-above-1", ["pricing", "--alpha", "1.5"], 2, "--alpha must be in (0, 1]"),
    ("pricing-alpha-negative", ["pricing", "--alpha", "-0.5"], 2, "--alpha must be in (0, 1]"),
    ("pricing-alpha-nan", ["pricing", "--alpha", "nan"], 2, "--alpha must be in (0, 1]"),
    ("pricing-alpha-words", ["pricing", "--alpha", "half"], 2, "--alpha must be a number"),
    ("audit-pricing-alpha-1e-100", ["pricing", "--alpha", "1e-100"], 2, "alpha must be >= 1e-15"),
    ("audit-pricing-alpha-1e-200", ["pricing", "--alpha", "1e-200"], 2, "alpha must be >= 1e-15"),
    ("audit-pricing-alpha-1e-300", ["pricing", "--alpha", "1e-300"], 2, "alpha must be >= 1e-15"),
    ("pricing-alpha-subnormal", ["pricing", "--alpha", "1e-320"], 2, "alpha must be >= 1e-15"),
    ("pricing-alpha-1e-19", ["pricing", "--alpha", "1e-19"], 2, "alpha must be >= 1e-15"),
    ("pricing-b-0", ["pricing", "--b", "0"], 2, "--b must be a finite number > 0"),
    ("pricing-b-negative", ["pricing", "--b", "-2"], 2, "--b must be a finite number > 0"),
    ("pricing-b-1e300", ["pricing", "--b", "1e300"], 2, "b must be <="),
    ("pricing-b-inf", ["pricing", "--b", "inf"], 2, "--b must be a finite number > 0"),
    ("pricing-rho-0", ["pricing", "--rho", "0"], 2, "--rho must be in (0, 1)"),
    ("pricing-rho-1", ["pricing", "--rho", "1"], 2, "--rho must be in (0, 1)"),
    ("pricing-rho-above", ["pricing", "--rho", "1.5"], 2, "--rho must be in (0, 1)"),
    (
        "pricing-horizon-negative",
        ["pricing", "--horizon", "-1"],
        2,
        "--horizon must be an integer >= 0",
    ),
    (
        "pricing-horizon-fraction",
        ["pricing", "--horizon", "1.5"],
        2,
        "--horizon must be an integer",
    ),
    (
        "pricing-horizon-1e8",
        ["pricing", "--horizon", "100000000"],
        2,
        "horizon must be <= 1,000,000",
    ),
    ("pricing-plot-suffix", ["pricing", "--plot", "fig.txt"], 2, "unsupported figure format"),
    ("pricing-plot-dir", ["pricing", "--plot", "dir"], 2, "is a directory"),
    (
        "pricing-figures-dir-is-file",
        ["pricing", "--figures-dir", "file"],
        2,
        "is a file, not a folder",
    ),
    # verify
    ("verify-missing", ["verify", "missing.json"], 2, "cannot read plan file"),
    ("verify-dir", ["verify", "dir"], 2, "dir"),
    ("verify-not-json", ["verify", "notjson.json"], 2, "is not valid JSON"),
    ("verify-binary", ["verify", "binary.json"], 2, "not UTF-8"),
    ("verify-deep", ["verify", "deep.json"], 2, "nested too deeply"),
    ("verify-array", ["verify", "array.json"], 2, "not an object"),
    ("verify-other-format", ["verify", "otherformat.json"], 2, "format is 'geojson'"),
    ("verify-long-integer", ["verify", "longint.json"], 2, "not valid JSON"),
    ("audit-verify-tampered-rides", ["verify", "tampered-rides.json"], 1, "rides = 7"),
    (
        "audit-verify-tampered-payment",
        ["verify", "tampered-payment.json"],
        1,
        "expected_payment = 99.0",
    ),
    (
        "audit-verify-tampered-delivery",
        ["verify", "tampered-delivery.json"],
        1,
        "mean_delivery_time = 1.0",
    ),
    ("verify-tampered-makespan", ["verify", "tampered-makespan.json"], 1, "makespan = 1.0"),
    (
        "verify-unknown-metric",
        ["verify", "tampered-unknown-metric.json"],
        1,
        "'speedup' is not a metric",
    ),
    # simulate, export, view
    ("cli-simulate-runs-0", ["simulate", "plan.json", "--runs", "0"], 2, "--runs must be >= 1"),
    (
        "simulate-runs-1e12",
        ["simulate", "plan.json", "--runs", "1000000000000"],
        2,
        "--runs must be <= 10,000",
    ),
    ("simulate-seed-negative", ["simulate", "plan.json", "--seed", "-1"], 2, "--seed must be >= 0"),
    ("simulate-plan-missing", ["simulate", "missing.json"], 2, "no such file"),
    (
        "simulate-executed-out-is-plan",
        ["simulate", "plan.json", "--executed-out", "plan.json"],
        2,
        "is also an input",
    ),
    ("simulate-plan-garbage", ["simulate", "binary.json"], 2, "not UTF-8"),
    (
        "export-out-is-plan",
        ["export", "plan.json", "--format", "geojson", "--out", "plan.json"],
        2,
        "is also an input",
    ),
    (
        "export-plan-garbage",
        ["export", "deep.json", "--format", "geojson", "--out", "x.geojson"],
        2,
        "nested too deeply",
    ),
    ("view-out-suffix", ["view", "plan.json", "--out", "page.txt"], 2, "unsupported page format"),
    ("view-out-is-dir", ["view", "plan.json", "--out", "dir"], 2, "is a directory"),
    ("view-plan-not-json", ["view", "notjson.json"], 2, "not valid JSON"),
    # reproduce and the top level
    ("reproduce-unknown-experiment", ["reproduce", "fig99"], 2, "fig99"),
    (
        "reproduce-config-binary",
        ["reproduce", "pricing", "--config", "bin.toml", "--out", "dir"],
        2,
        "not a UTF-8 text file",
    ),
    (
        "reproduce-out-is-file",
        ["reproduce", "pricing", "--out", "file"],
        2,
        "is a file, not a folder",
    ),
    ("no-command", [], 2, "usage"),
    ("unknown-command", ["fly"], 2, "invalid choice: 'fly'"),
]


@pytest.mark.parametrize(("argv", "code", "needle"), [c[1:] for c in CLI], ids=[c[0] for c in CLI])
def test_cli_bad_input(
    argv: list[str], code: int, needle: str, workdir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    if any(a.startswith("/proc") for a in argv) and not Path("/proc/self").exists():
        pytest.skip("no /proc")
    before = _snapshot(workdir)
    got, out, err = _run(argv, capsys)
    assert got == code, (out, err)
    text = err if code == 2 else out + err
    assert needle in text, text
    assert "Traceback" not in out + err
    if code == 2:
        assert err.strip(), "an error must be reported"
        lines = [line for line in err.splitlines() if line.startswith("uavhitch")]
        assert len(lines) <= 1 or "usage" in err
    assert _snapshot(workdir) == before  # inputs unchanged, nothing written


def test_catalogue_ids_are_distinct() -> None:
    ids = [c[0] for c in CLI] + [c[0] for c in LIBRARY]
    assert len(ids) == len(set(ids))
    assert len({tuple(c[1]) for c in CLI}) == len(CLI)
    assert len(ids) >= 150


# -------------------------------------------------------------- library cases


def _plan_file(name: str) -> Callable[[Path], Any]:
    from uavhitch.plan import read_plan

    return lambda d: read_plan(d / name)


def _allocate(**kw: Any) -> Callable[[Path], Any]:
    from uavhitch.allocation import allocate

    def call(_: Path) -> Any:
        rng = np.random.default_rng(0)
        xy = rng.uniform(0, 5000, (8, 2))
        t = np.linalg.norm(xy[:, None] - xy[None], axis=2) / 15.0
        args = {"times": t, "depots": [0, 1], "packages": [2, 3, 4, 5, 6, 7], "n_uavs": 2}
        args.update(kw)
        return allocate(
            args.pop("times"), args.pop("depots"), args.pop("packages"), args.pop("n_uavs"), **args
        )

    return call


def _pricing(func: str, *args: Any, **kw: Any) -> Callable[[Path], Any]:
    from uavhitch import pricing

    return lambda _: getattr(pricing, func)(*args, **kw)


_NET: dict[str, Any] = {}


def _network() -> Any:
    from uavhitch.scenario import build_network

    if "net" not in _NET:
        _NET["net"] = build_network("coquimbo", n_interchanges=10, n_routes=5, seed=0)
    return _NET["net"]


def _scenario(**kw: Any) -> Callable[[Path], Any]:
    from uavhitch.scenario import make_scenario

    def call(_: Path) -> Any:
        net = _network()
        args: dict[str, Any] = {"n_depots": 2, "n_packages": 5, "n_uavs": 2}
        nodes = list(net.node_order)
        for key in ("depot_nodes", "package_nodes"):
            if key in kw and isinstance(kw[key], list):
                kw[key] = [nodes[i] for i in kw[key]]
        args.update(kw)
        return make_scenario(net, **args)

    return call


def _uav(**kw: Any) -> Callable[[Path], Any]:
    from uavhitch.scenario import UavParams

    return lambda _: UavParams(**kw)


def _build(**kw: Any) -> Callable[[Path], Any]:
    from uavhitch.scenario import build_network

    return lambda _: build_network("coquimbo", **kw)


def _csp(edge: dict[str, Any], **kw: Any) -> Callable[[Path], Any]:
    from uavhitch.planning import constrained_shortest_path

    def call(_: Path) -> Any:
        g = nx.DiGraph()
        g.add_edge("s", "a", **{"weight": 1.0, "flight": 1.0, **edge})
        g.add_edge("a", "t", weight=1.0, flight=1.0)
        args: dict[str, Any] = {"resources": ("flight",), "budgets": (5.0,)}
        args.update(kw)
        return constrained_shortest_path(g, "s", "t", **args)

    return call


def _verify(obj: Any, **kw: Any) -> Callable[[Path], Any]:
    from uavhitch.verify import verify_plan

    return lambda _: verify_plan(obj, **kw)


def _check(name: str) -> Callable[[Path], Any]:
    from uavhitch.verify import check_plan

    return lambda d: check_plan(d / name)


def _simulate(**kw: Any) -> Callable[[Path], Any]:
    from uavhitch.plan import read_plan
    from uavhitch.simulate import simulate_plan

    return lambda d: simulate_plan(read_plan(d / "plan.json"), alpha={}, **kw)


def _road(name: str) -> Callable[[Path], Any]:
    from uavhitch.network import read_graphml, validate_road_graph

    return lambda d: validate_road_graph(read_graphml(d / name))


def _graph(mutate: Callable[[nx.MultiDiGraph], None]) -> Callable[[Path], Any]:
    from uavhitch.network import validate_road_graph

    def call(_: Path) -> Any:
        g = _grid()
        mutate(g)
        return validate_road_graph(g)

    return call


def _set_xy(g: nx.MultiDiGraph, node: int, x: float, y: float) -> None:
    g.nodes[node]["x"], g.nodes[node]["y"] = x, y


#: (id, call on the work folder, expected exception, fragment of its message)
LIBRARY: list[tuple[str, Callable[[Path], Any], type[Exception], str]] = [
    # read_plan
    ("audit-read-plan-garbage", _plan_file("binary.json"), InvalidInputError, "not UTF-8"),
    ("audit-read-plan-deep", _plan_file("deep.json"), InvalidInputError, "nested too deeply"),
    ("read-plan-not-json", _plan_file("notjson.json"), InvalidInputError, "not valid JSON"),
    ("read-plan-array", _plan_file("array.json"), InvalidInputError, "must be a JSON object"),
    ("read-plan-other-format", _plan_file("otherformat.json"), InvalidInputError, "plan.format"),
    ("read-plan-long-integer", _plan_file("longint.json"), InvalidInputError, "not valid JSON"),
    ("read-plan-folder", _plan_file("dir"), InvalidInputError, "is a directory"),
    ("read-plan-missing", _plan_file("missing.json"), InvalidInputError, "cannot read plan file"),
    ("read-plan-toml", _plan_file("s.toml"), InvalidInputError, "not valid JSON"),
    # verify / check_plan
    (
        "verify-rel-tol-negative",
        _verify({"format": "uavhitch-plan"}, rel_tol=-1.0),
        InvalidInputError,
        "rel_tol",
    ),
    (
        "verify-abs-tol-nan",
        _verify({"format": "uavhitch-plan"}, abs_tol=math.nan),
        InvalidInputError,
        "abs_tol",
    ),
    ("verify-a-number", _verify(42), InvalidInputError, "cannot verify a int"),
    ("verify-a-list-text", _verify("[1, 2]"), InvalidInputError, "not an object"),
    ("verify-no-format", _verify({"version": 1}), InvalidInputError, "no 'format' field"),
    ("check-plan-tampered-rides", _check("tampered-rides.json"), PlanInvalidError, "rides = 7"),
    (
        "check-plan-tampered-payment",
        _check("tampered-payment.json"),
        PlanInvalidError,
        "expected_payment",
    ),
    (
        "check-plan-tampered-delivery",
        _check("tampered-delivery.json"),
        PlanInvalidError,
        "mean_delivery_time",
    ),
    # allocate
    ("audit-allocate-seed-negative", _allocate(seed=-1), InvalidInputError, "seed must be >= 0"),
    ("allocate-seed-float", _allocate(seed=1.5), InvalidInputError, "seed must be an integer"),
    ("allocate-seed-2e64", _allocate(seed=2**64), InvalidInputError, "64-bit integers"),
    (
        "audit-allocate-routing-time-limit-negative",
        _allocate(method="routing", time_limit=-1),
        InvalidInputError,
        "time_limit must be > 0",
    ),
    (
        "allocate-time-limit-nan",
        _allocate(method="routing", time_limit=math.nan),
        InvalidInputError,
        "time_limit must be a finite number",
    ),
    (
        "allocate-time-limit-zero",
        _allocate(time_limit=0.0),
        InvalidInputError,
        "time_limit must be > 0",
    ),
    (
        "audit-allocate-n-uavs-1e7",
        _allocate(n_uavs=10**7),
        InvalidInputError,
        "n_uavs must be <= 100,000",
    ),
    ("allocate-n-uavs-0", _allocate(n_uavs=0), InvalidInputError, "n_uavs must be >= 1"),
    ("allocate-n-uavs-bool", _allocate(n_uavs=True), InvalidInputError, "n_uavs"),
    (
        "allocate-method-unknown",
        _allocate(method="greedy"),
        InvalidInputError,
        "unknown allocation method",
    ),
    ("allocate-depot-twice", _allocate(depots=[0, 0]), InvalidInputError, "depots"),
    ("allocate-depot-is-package", _allocate(depots=[0, 2]), InvalidInputError, "both"),
    ("allocate-times-not-square", _allocate(times=np.ones((8, 7))), InvalidInputError, "square"),
    (
        "allocate-times-negative",
        _allocate(times=-np.ones((8, 8))),
        InvalidInputError,
        "negative values",
    ),
    ("allocate-times-nan", _allocate(times=np.full((8, 8), np.nan)), InvalidInputError, "NaN"),
    ("allocate-package-out-of-range", _allocate(packages=[2, 99]), InvalidInputError, "99"),
    # Stage I pricing
    (
        "audit-monte-carlo-runs-1e13",
        _pricing("monte_carlo", 0.5, b=2.0, rho=0.9, horizon=10, runs=10**13),
        InvalidInputError,
        "bytes of arrays per run",
    ),
    (
        "monte-carlo-runs-1",
        _pricing("monte_carlo", 0.5, b=2.0, rho=0.9, runs=1),
        InvalidInputError,
        "runs must be >= 2",
    ),
    (
        "monte-carlo-seed-negative",
        _pricing("monte_carlo", 0.5, b=2.0, rho=0.9, runs=10, seed=-1),
        InvalidInputError,
        "seed must be >= 0",
    ),
    (
        "monte-carlo-confidence",
        _pricing("monte_carlo", 0.5, b=2.0, rho=0.9, runs=10, confidence=2.0),
        InvalidInputError,
        "confidence",
    ),
    (
        "monte-carlo-alpha-0",
        _pricing("monte_carlo", 0.0, b=2.0, rho=0.9, runs=10),
        InvalidInputError,
        "alpha must be in (0, 1]",
    ),
    (
        "analyse-alpha-1e-100",
        _pricing("analyse", 1e-100, b=2.0, rho=0.9, horizon=10),
        InvalidInputError,
        "alpha must be >= 1e-15",
    ),
    (
        "closed-form-alpha-1e-300",
        _pricing("closed_form", 1e-300, b=2.0, rho=0.9, horizon=10),
        InvalidInputError,
        "alpha must be >= 1e-15",
    ),
    (
        "expected-payment-alpha-1e-200",
        _pricing("expected_payment", 1e-200, b=2.0, rho=0.9),
        InvalidInputError,
        "alpha must be >= 1e-15",
    ),
    (
        "closed-form-rho-1",
        _pricing("closed_form", 0.5, b=2.0, rho=1.0, horizon=10),
        InvalidInputError,
        "rho must be in (0, 1)",
    ),
    (
        "closed-form-b-negative",
        _pricing("closed_form", 0.5, b=-2.0, rho=0.9, horizon=10),
        InvalidInputError,
        "b must be > 0",
    ),
    (
        "closed-form-horizon-negative",
        _pricing("closed_form", 0.5, b=2.0, rho=0.9, horizon=-3),
        InvalidInputError,
        "horizon must be >= 0",
    ),
    (
        "pricing-params-slot-1e12",
        _pricing("PricingParams", slot_seconds=1e12),
        InvalidInputError,
        "slot_seconds must be <= 3600",
    ),
    # scenarios and networks
    (
        "audit-make-scenario-n-depots-vs-nodes",
        _scenario(n_depots=5, depot_nodes=[0]),
        InvalidInputError,
        "n_depots: 5 but depot_nodes has 1",
    ),
    (
        "make-scenario-n-packages-vs-nodes",
        _scenario(n_packages=3, package_nodes=[5, 6]),
        InvalidInputError,
        "n_packages: 3 but package_nodes has 2",
    ),
    (
        "audit-make-scenario-duplicate-depots",
        _scenario(n_depots=2, depot_nodes=[0, 0]),
        InvalidInputError,
        "given more than once",
    ),
    (
        "audit-make-scenario-depot-is-package",
        _scenario(n_depots=1, depot_nodes=[0], n_packages=2, package_nodes=[0, 5]),
        InvalidInputError,
        "at the position of a depot",
    ),
    (
        "make-scenario-packages-1e12",
        _scenario(n_packages=10**12),
        InvalidInputError,
        "on the plan path",
    ),
    ("make-scenario-seed-negative", _scenario(seed=-1), InvalidInputError, "seed must be >= 0"),
    ("make-scenario-uavs-0", _scenario(n_uavs=0), InvalidInputError, "n_uavs"),
    ("make-scenario-depots-0", _scenario(n_depots=0), InvalidInputError, "n_depots"),
    ("uav-speed-0", _uav(speed=0.0), InvalidInputError, "uav.speed"),
    ("uav-speed-1e300", _uav(speed=1e300), InvalidInputError, "no UAV flies faster"),
    ("uav-budget-negative", _uav(flight_budget=-1.0), InvalidInputError, "uav.flight_budget"),
    ("uav-budget-1e300", _uav(flight_budget=1e300), InvalidInputError, "11.6 days"),
    ("uav-budget-mode", _uav(budget_mode="sometimes"), InvalidInputError, "budget_mode"),
    (
        "audit-build-network-routes-1e8",
        _build(n_routes=10**8),
        InvalidInputError,
        "n_routes must be <= 5,000",
    ),
    (
        "build-network-routes-negative",
        _build(n_routes=-1),
        InvalidInputError,
        "n_routes must be >= 0",
    ),
    ("build-network-seed-negative", _build(seed=-1), InvalidInputError, "seed must be >= 0"),
    (
        "build-network-interchanges-0",
        _build(n_interchanges=0),
        InvalidInputError,
        "n_interchanges must be >= 1",
    ),
    (
        "build-network-graphml-and-osm",
        _build(graphml="a.graphml", osm="b.osm"),
        InvalidInputError,
        "not both",
    ),
    # road graphs
    (
        "audit-read-graphml-duplicate-id",
        _road("dup.graphml"),
        InvalidInputError,
        "duplicate node id",
    ),
    ("audit-road-graph-one-point", _road("onepoint.graphml"), InvalidInputError, "one point"),
    ("audit-road-graph-1e300", _road("huge.graphml"), InvalidInputError, "absurd coordinates"),
    (
        "road-graph-lengths-1e5",
        _road("stretched.graphml"),
        InvalidInputError,
        "straight-line distance",
    ),
    (
        "road-graph-one-node-far-away",
        _graph(lambda g: _set_xy(g, 3, 1e12, 0.0)),
        InvalidInputError,
        "absurd coordinates",
    ),
    (
        "road-graph-lengths-1e-5",
        _graph(lambda g: [d.update(length=d["length"] * 1e-5) for *_, d in g.edges(data=True)]),
        InvalidInputError,
        "straight-line distance",
    ),
    (
        "road-graph-not-a-graph",
        lambda _: __import__("uavhitch.network", fromlist=["x"]).validate_road_graph([1, 2]),
        InvalidInputError,
        "expected a networkx",
    ),
    # constrained shortest path
    ("audit-csp-string-weight", _csp({"weight": "2"}), InvalidInputError, "not a number"),
    (
        "audit-csp-unknown-node-resource",
        _csp({}, node_resources=("battery",)),
        InvalidInputError,
        "no node has attribute 'battery'",
    ),
    ("csp-negative-weight", _csp({"weight": -1.0}), InvalidInputError, "must be finite and >= 0"),
    (
        "csp-missing-resource",
        _csp({}, resources=("energy",)),
        InvalidInputError,
        "has no attribute 'energy'",
    ),
    (
        "csp-budgets-mismatch",
        _csp({}, budgets=(1.0, 2.0)),
        InvalidInputError,
        "give one budget per resource",
    ),
    ("csp-bool-weight", _csp({"weight": True}), InvalidInputError, "not a number"),
    # simulate
    ("simulate-runs-0", _simulate(runs=0), InvalidInputError, "runs must be >= 1"),
    (
        "audit-simulate-runs-1e12",
        _simulate(runs=10**12),
        InvalidInputError,
        "runs must be <= 10,000",
    ),
]


@pytest.mark.parametrize(
    ("call", "error", "needle"), [c[1:] for c in LIBRARY], ids=[c[0] for c in LIBRARY]
)
def test_library_bad_input(
    call: Callable[[Path], Any], error: type[Exception], needle: str, workdir: Path
) -> None:
    before = _snapshot(workdir)
    with pytest.raises(UavHitchError) as info:
        call(workdir)
    assert isinstance(info.value, error), repr(info.value)
    assert needle in str(info.value), str(info.value)
    assert _snapshot(workdir) == before
