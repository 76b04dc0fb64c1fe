"""The viewer's page without a browser: safe embedding, its data, and the commands."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from uavhitch.cli import main
from uavhitch.plan import Plan, RideLeg, write_plan
from uavhitch.viewer import embed_json, render_view, view_data

SMALL = ["--packages", "12", "--uavs", "3", "--depots", "2", "--interchanges", "25"]
SMALL += ["--routes", "12", "--flight-budget", "420", "--seed", "4"]


def _page_data(html: str) -> dict:
    match = re.search(
        r'<script type="application/json" id="uavhitch-data">(.*?)</script>', html, re.S
    )
    assert match, "no data element"
    return json.loads(match.group(1))


@given(st.recursive(st.text(), lambda c: st.lists(c) | st.dictionaries(st.text(), c)))
def test_embedded_json_cannot_close_the_script_and_reads_back(value) -> None:
    text = embed_json(value)
    assert "<" not in text and ">" not in text and "&" not in text
    assert "\u2028" not in text and "\u2029" not in text
    assert json.loads(text) == value


@pytest.fixture(scope="module")
def plan(tmp_path_factory) -> Plan:
    from uavhitch.plan import read_plan

    out = tmp_path_factory.mktemp("view") / "plan.json"
    assert main(["plan", *SMALL, "--out", str(out)]) == 0
    return read_plan(out)


def test_view_data_holds_every_uav_leg_and_failure(plan: Plan) -> None:
    data = view_data(plan)
    (panel,) = data["panels"]
    assert [u["id"] for u in panel["uavs"]] == [u.id for u in plan.uavs]
    assert panel["n_legs"] == sum(len(s.legs) for _, s in plan.subtasks()) == len(panel["legs"])
    assert panel["leg_start"][-1] == panel["n_legs"]
    ids = data["nodes"]["id"]
    failed = {ids[k] for k, s in enumerate(panel["pkg_status"]) if s == 1}
    assert failed == {f.package for f in plan.failed}
    rides = [leg for _, s in plan.subtasks() for leg in s.legs if isinstance(leg, RideLeg)]
    assert sum(len(o) // 3 for o in panel["occ"]) == len(rides)
    assert data["road"] is not None and data["t_end"] >= plan.makespan
    for u in panel["uavs"]:
        assert u["t"] == sorted(u["t"]) and len(u["s"]) == len(u["t"]) - 1


def test_the_page_is_one_offline_file(plan: Plan) -> None:
    html = render_view(plan)
    assert "http://" not in html and "https://" not in html.replace("https://json-schema", "")
    assert "default-src 'none'" in html  # the page may load nothing
    assert _page_data(html)["panels"][0]["label"] == "plan"


def test_cli_view_writes_the_page_and_refuses_to_overwrite_the_plan(
    plan: Plan, tmp_path: Path, capsys
) -> None:
    path = tmp_path / "p.json"
    write_plan(plan, path)
    assert main(["view", str(path)]) == 0
    assert (tmp_path / "p.html").is_file()
    assert main(["view", str(path), "--out", str(path)]) == 2
    assert "is also an input" in capsys.readouterr().err
    assert main(["view", str(path), "--out", str(tmp_path / "p.txt")]) == 2
    assert main(["view", str(path), "--compare", str(tmp_path / "none.json")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_plan_view_and_simulate_view(tmp_path: Path, capsys) -> None:
    out = tmp_path / "plan.json"
    assert main(["plan", *SMALL, "--out", str(out), "--view"]) == 0
    assert "view" in capsys.readouterr().out
    single = _page_data((tmp_path / "plan.html").read_text())
    assert len(single["panels"]) == 1
    page = tmp_path / "both.html"
    assert main(["plan", *SMALL, "--out", str(out), "--simulate", "1", "--view", str(page)]) == 0
    data = _page_data(page.read_text())
    assert [p["label"] for p in data["panels"]] == ["planned", "executed"]
    assert data["panels"][1]["executed"] is True
    assert [u["id"] for u in data["panels"][0]["uavs"]] == [
        u["id"] for u in data["panels"][1]["uavs"]
    ]


def test_plan_view_path_is_checked_before_any_work(tmp_path: Path, capsys) -> None:
    out = tmp_path / "plan.json"
    assert main(["plan", *SMALL, "--out", str(out), "--view", str(tmp_path / "x.png")]) == 2
    assert "unsupported page format" in capsys.readouterr().err
    assert not out.exists()


def test_a_plan_without_geometry_is_still_drawn(plan: Plan) -> None:
    from uavhitch.geometry import without_geometry

    data = view_data(without_geometry(plan))
    assert data["road"] is None and data["crs"] is None
    # routes fall back to straight lines through their stops
    assert [len(r["xy"]) for r in data["routes"]] == [
        2 * len(route.stops) for route in plan.routes.values()
    ]
    assert len(data["panels"][0]["uavs"]) == len(plan.uavs)
    assert "uavhitch-data" in render_view(without_geometry(plan))
