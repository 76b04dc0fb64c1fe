"""The HTML viewer in a real headless browser (Debian's Chromium through Playwright).

Skipped, with the reason, when Playwright or a Chromium binary is missing; `.ci/run`
installs Chromium first, and the test extra brings Playwright (its Python package only:
it drives the system browser, nothing is downloaded).
"""

from __future__ import annotations

import io
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from uavhitch.plan import FlyLeg, HoldLeg, Plan, RideLeg
from uavhitch.verify import verify_plan
from uavhitch.viewer import write_view

playwright_api = pytest.importorskip(
    "playwright.sync_api", reason="Playwright is not installed (pip install playwright)"
)

_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


def _chromium() -> str | None:
    for name in (os.environ.get("UAVHITCH_CHROMIUM"), "chromium", "chromium-browser"):
        if name and (found := shutil.which(name)):
            return found
    return "/usr/bin/chromium" if Path("/usr/bin/chromium").is_file() else None


@pytest.fixture(scope="module")
def browser():
    path = _chromium()
    if path is None:
        pytest.skip("no Chromium binary found (apt-get install chromium, or set UAVHITCH_CHROMIUM)")
    with playwright_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=path, args=_ARGS)
        yield b
        b.close()


@pytest.fixture(scope="module")
def scenario():
    import uavhitch.scenario as scen

    net = scen.build_network("coquimbo", n_interchanges=25, n_routes=12, seed=1)
    return scen.make_scenario(
        net,
        n_depots=2,
        n_packages=16,
        n_uavs=4,
        uav=scen.UavParams(speed=15.0, flight_budget=420.0),
        seed=4,
    )


@pytest.fixture(scope="module")
def plan(scenario) -> Plan:
    from uavhitch.solver import solve

    p = solve(scenario).plan
    assert p.failed and any(isinstance(leg, RideLeg) for _, s in p.subtasks() for leg in s.legs)
    return p


class Page:
    """A loaded view with its console errors and network requests."""

    def __init__(self, browser, url: str) -> None:
        self.errors: list[str] = []
        self.requests: list[str] = []
        self.page = browser.new_page(viewport={"width": 1300, "height": 820})
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.goto(url)
        self.page.wait_for_function("() => window.uavhitchView && window.uavhitchView.ready")

    def js(self, expr: str, arg=None):
        return self.page.evaluate(expr, arg)

    def set_slider(self, t: float) -> None:
        self.page.locator("#time").evaluate(
            "(el, v) => { el.value = String(v); el.dispatchEvent(new Event('input')); }", t
        )

    def close(self) -> None:
        self.page.close()


@pytest.fixture()
def view(browser, plan: Plan, tmp_path: Path):
    path = write_view(plan, tmp_path / "plan.html")
    pages: list[Page] = []

    def open_at(fragment: str = "") -> Page:
        page = Page(browser, path.as_uri() + fragment)
        pages.append(page)
        return page

    yield open_at
    for page in pages:
        page.close()


def _expected_xy(plan: Plan, uav: int, t: float) -> tuple[float, float, str] | None:
    """Where a UAV is at ``t`` by the plan itself (flights and waits only; None in rides)."""
    for s in plan.uavs[uav].subtasks:
        for leg in s.legs:
            if isinstance(leg, FlyLeg) and leg.depart <= t < leg.arrive:
                a, b = plan.nodes[leg.from_], plan.nodes[leg.to]
                f = (t - leg.depart) / (leg.arrive - leg.depart)
                return a.x + (b.x - a.x) * f, a.y + (b.y - a.y) * f, "flying"
            if isinstance(leg, RideLeg) and leg.board <= t < leg.depart:
                n = plan.nodes[leg.from_]
                return n.x, n.y, "waiting"
            if isinstance(leg, HoldLeg) and leg.start <= t < leg.end:
                n = plan.nodes[leg.at]
                return n.x, n.y, "holding"
            if isinstance(leg, RideLeg) and leg.depart <= t < leg.arrive:
                return None
    return None


def test_page_loads_draws_the_network_and_every_uav(view, plan: Plan) -> None:
    page = view()
    assert page.errors == []
    road = plan.road
    assert road is not None
    pairs = {(min(a, b), max(a, b)) for a, b in zip(road.u, road.v, strict=True) if a != b}
    assert page.js("uavhitchView.roadSegmentsDrawn") == len(pairs)
    assert page.js("uavhitchView.routesDrawn") == len(plan.routes)
    markers = page.js("uavhitchView.markers(0)")
    assert [m["id"] for m in markers] == [u.id for u in plan.uavs if u.subtasks]
    # at t = 0 every UAV is at the depot its first subtask starts from
    for m, u in zip(markers, [u for u in plan.uavs if u.subtasks], strict=True):
        sx, sy = page.js("(id) => uavhitchView.screenOf(id)", u.subtasks[0].depot_from)
        assert abs(m["x"] - sx) < 0.5 and abs(m["y"] - sy) < 0.5
    # offline: the page asks for nothing but itself
    assert all(r.startswith("file:") for r in page.requests), page.requests


def test_markers_follow_the_plan_when_the_slider_moves(view, plan: Plan) -> None:
    page = view()
    before = page.js("uavhitchView.markers(0)")
    origin = page.js("JSON.parse(document.getElementById('uavhitch-data').textContent).origin")
    checked = 0
    for t in np.linspace(0.05, 0.95, 7) * plan.makespan:
        page.set_slider(float(t))
        assert page.js("uavhitchView.time()") == pytest.approx(t)
        for k, (uid, x, y, state) in enumerate(page.js("uavhitchView.world(0)")):
            assert uid == plan.uavs[k].id
            expected = _expected_xy(plan, k, float(t))
            if expected is None:
                continue
            ex, ey, estate = expected
            assert abs(x + origin[0] - ex) < 0.5 and abs(y + origin[1] - ey) < 0.5
            assert state == estate
            checked += 1
    assert checked >= 5
    after = page.js("uavhitchView.markers(0)")
    assert any((a["x"], a["y"]) != (b["x"], b["y"]) for a, b in zip(before, after, strict=True))
    assert page.errors == []


def test_fragment_opens_the_page_at_that_time(view, plan: Plan) -> None:
    t = round(plan.makespan / 3, 1)
    page = view(f"#t={t}")
    assert page.js("uavhitchView.time()") == pytest.approx(t)
    assert float(page.js("document.getElementById('time').value")) == pytest.approx(t)
    assert page.js("document.getElementById('clock').textContent").startswith(f"t = {t:.1f} s")
    page.set_slider(100.0)
    page.page.wait_for_function("() => location.hash === '#t=100.0'")


def test_screenshot_at_a_fixed_time_is_not_blank(view, plan: Plan) -> None:
    image = pytest.importorskip("matplotlib.image")
    page = view(f"#t={plan.makespan / 2:.1f}")
    png = page.page.locator("canvas.map").first.screenshot()
    pixels = image.imread(io.BytesIO(png), format="png")[..., :3]
    assert pixels.std() > 0.02  # a blank canvas has none
    colours = {tuple(c) for c in (pixels.reshape(-1, 3) * 255).astype(int)[::7].tolist()}
    assert len(colours) > 50


def test_clicking_a_uav_lists_its_legs(view, plan: Plan) -> None:
    page = view(f"#t={plan.makespan / 4:.1f}")
    marker = page.js("uavhitchView.markers(0)")[1]
    box = page.page.locator("canvas.map").first.bounding_box()
    page.page.mouse.click(box["x"] + marker["x"], box["y"] + marker["y"])
    info = page.js("document.getElementById('info').textContent")
    assert f"UAV {marker['id']}" in info
    u = next(u for u in plan.uavs if u.id == marker["id"])
    rows = page.js("document.querySelectorAll('#info table.legs tr').length")
    assert rows == 1 + sum(len(s.legs) for s in u.subtasks)


def test_clicking_an_interchange_shows_its_occupancy(view, plan: Plan) -> None:
    busy: dict[str, int] = {}
    for _, s in plan.subtasks():
        for leg in s.legs:
            if isinstance(leg, RideLeg):
                busy[leg.from_] = busy.get(leg.from_, 0) + 1
    node = max(busy, key=lambda k: busy[k])
    page = view(f"#t={plan.makespan + 1:.1f}")  # every UAV home: nothing covers the node
    x, y = page.js("(id) => uavhitchView.screenOf(id)", node)
    box = page.page.locator("canvas.map").first.bounding_box()
    page.page.mouse.click(box["x"] + x, box["y"] + y)
    info = page.js("document.getElementById('info').textContent")
    assert f"Interchange {node}" in info
    assert f"{busy[node]} boardings" in info
    assert page.js("document.querySelectorAll('#info canvas.occupancy').length") == 1
    assert page.js("document.querySelectorAll('#info table.legs tr').length") == 1 + busy[node]


def test_failed_packages_are_listed_with_their_reason(view, plan: Plan) -> None:
    page = view()
    text = page.js("document.getElementById('failed').textContent")
    for f in plan.failed:
        assert f"{f.package}: {f.reason}" in text


def _hostile(plan: Plan) -> tuple[Plan, dict[str, str]]:
    names = {
        "u0": '<img src=x onerror="window.__pwned=1">',
        "d0": "</script><script>window.__pwned=2</script>",
        "r0": '"><svg onload="window.__pwned=3">',
        "cabps": "<b onmouseover=window.__pwned=4>cabps</b>",
    }
    text = plan.to_json()
    for old, new in names.items():
        text = text.replace(json.dumps(old), json.dumps(new))
    data = json.loads(text)
    data["failed"][0]["reason"] = "<script>window.__pwned=5</script> & onerror=alert(1)"
    hostile = Plan.from_dict(data)
    assert verify_plan(hostile) == []
    return hostile, names


def test_hostile_names_are_shown_as_text_and_run_nothing(browser, plan: Plan, tmp_path) -> None:
    hostile, names = _hostile(plan)
    path = write_view(hostile, tmp_path / "hostile.html")
    html = path.read_text()
    assert "<script>window.__pwned" not in html and "<img src=x" not in html
    page = Page(browser, path.as_uri())
    try:
        page.js("(id) => uavhitchView.selectUav(0, id)", names["u0"])
        page.page.wait_for_timeout(200)
        assert page.js("window.__pwned") is None
        assert page.errors == []
        assert page.js("document.querySelectorAll('img, svg').length") == 0
        assert page.js("document.scripts.length") == 2  # the data and the viewer's own
        handlers = "[onerror], [onload], [onmouseover]"
        assert page.js(f"document.querySelectorAll('{handlers}').length") == 0
        info = page.js("document.getElementById('info').textContent")
        assert names["u0"] in info and names["d0"] in info
        assert names["cabps"] in page.js("document.title")
        failed = page.js("document.getElementById('failed').textContent")
        assert hostile.failed[0].reason in failed
    finally:
        page.close()


def test_compare_mode_draws_the_executed_run_beside_the_plan(
    browser, plan: Plan, scenario, tmp_path
) -> None:
    from uavhitch.execute import StageIWaits, execute_plan
    from uavhitch.simulate import alpha_by_interchange

    executed = execute_plan(
        plan, waits=StageIWaits(alpha_by_interchange(scenario), scenario.pricing), seed=1
    )
    path = write_view(plan, tmp_path / "compare.html", compare=executed)
    page = Page(browser, path.as_uri() + f"#t={plan.makespan / 2:.1f}")
    try:
        assert page.errors == []
        assert page.js("uavhitchView.panels") == 2
        assert page.js("document.querySelectorAll('canvas.map').length") == 2
        planned = page.js("uavhitchView.world(0)")
        realised = page.js("uavhitchView.world(1)")
        assert [m[0] for m in planned] == [m[0] for m in realised]
        assert planned != realised  # random waits move the executed run off the plan
        labels = page.js(
            "Array.from(document.querySelectorAll('.panel-label')).map(e => e.textContent)"
        )
        assert labels == ["planned", "executed"]
    finally:
        page.close()


def test_play_moves_the_clock_and_pause_stops_it(view, plan: Plan) -> None:
    page = view("#t=10")
    page.page.select_option("#speed", "1200")
    page.page.click("#play")
    page.page.wait_for_function("() => uavhitchView.time() > 200")
    page.page.click("#play")  # pause
    stopped = page.js("uavhitchView.time()")
    page.page.wait_for_timeout(300)
    assert page.js("uavhitchView.time()") == stopped
    assert page.js("document.getElementById('play').textContent").endswith("play")
    assert page.errors == []
