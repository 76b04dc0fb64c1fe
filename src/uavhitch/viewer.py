"""An interactive, self-contained, offline HTML view of a plan (and of an executed run).

:func:`write_view` writes one HTML file that needs no server, tile service or CDN:
the roads are drawn from the plan's own ``road`` network (:mod:`uavhitch.geometry`),
in the plan's projected metres, on a plain ``<canvas>`` by a small script shipped in
the package (``uavhitch/data/viewer/``, MIT like uavhitch; no third-party code). The
page shows roads, routes, interchanges, depots and packages; animates every UAV along
its legs with a time slider and play/pause, coloured by what it does (idle, flying,
waiting for a vehicle, riding, holding for a free slot); a click on a UAV lists its
legs, on an interchange its occupancy over time, on a package its delivery or the
reason it failed. ``#t=SECONDS`` in the address opens it at that time (and the page
keeps the address in step, so a link shares the moment).

With ``compare`` (an executed run of the same plan, e.g. from :mod:`uavhitch.execute`
or ``uavhitch simulate --executed-out``) both runs are drawn side by side on one
clock, so that where the execution slips from the plan is seen at a glance.

Everything from the user's files (ids, names, reasons) is data, never markup: the
data are embedded as JSON in a ``<script type="application/json">`` element with
``<``, ``>`` and ``&`` escaped, read with ``JSON.parse`` and shown with
``textContent``; a Content-Security-Policy forbids every network request.
"""

from __future__ import annotations

import json
import logging
import math
from importlib import resources
from pathlib import Path
from typing import Any

from uavhitch._io import atomic_write
from uavhitch.errors import InvalidInputError
from uavhitch.export._features import locate, uav_tracks
from uavhitch.plan import FlyLeg, HoldLeg, Plan

__all__ = ["render_view", "view_data", "write_view"]

logger = logging.getLogger(__name__)

_KIND = {"depot": 0, "package": 1, "interchange": 2}
_LEG = {"fly": 0, "hold": 1, "ride": 2}


def _r1(x: float) -> float:
    return round(x, 1)


def _r3(x: float) -> float:
    return round(x, 3)


def view_data(
    plan: Plan,
    *,
    compare: Plan | None = None,
    labels: tuple[str, str] | None = None,
    title: str | None = None,
) -> dict[str, Any]:
    """The JSON the page draws: shared nodes, roads and routes, one panel per run.

    Coordinates are metres relative to ``origin`` rounded to 0.1 m, times rounded to
    1 ms (the page animates; the plan file keeps the exact values).
    """
    plans = [plan] if compare is None else [plan, compare]
    if labels is None:
        labels = ("planned", "executed") if compare is not None else ("plan", "")
    ids: list[str] = []
    index: dict[str, int] = {}
    for p in plans:
        for nid in p.nodes:
            if nid not in index:
                index[nid] = len(ids)
                ids.append(nid)
    base = plans[0]

    def node_of(nid: str) -> Any:
        for p in plans:
            if nid in p.nodes:
                return p.nodes[nid]
        raise KeyError(nid)

    road_plan = next((p for p in plans if p.road is not None), None)
    xs = [node_of(n).x for n in ids] + (
        list(road_plan.road.x) if road_plan and road_plan.road else []
    )
    ys = [node_of(n).y for n in ids] + (
        list(road_plan.road.y) if road_plan and road_plan.road else []
    )
    ox = math.floor(min(xs)) if xs else 0.0
    oy = math.floor(min(ys)) if ys else 0.0
    nodes = {
        "id": ids,
        "k": [_KIND[node_of(n).kind] for n in ids],
        "x": [_r1(node_of(n).x - ox) for n in ids],
        "y": [_r1(node_of(n).y - oy) for n in ids],
        "w": [node_of(n).wait for n in ids],
        "road": [node_of(n).road_node for n in ids],
    }
    road = None
    if road_plan is not None and road_plan.road is not None:
        r = road_plan.road
        pairs = sorted({(min(a, b), max(a, b)) for a, b in zip(r.u, r.v, strict=True) if a != b})
        road = {
            "x": [_r1(x - ox) for x in r.x],
            "y": [_r1(y - oy) for y in r.y],
            "e": [k for pair in pairs for k in pair],
        }
    route_ids: list[str] = []
    routes = []
    road_xy: dict[str, tuple[float, float]] = {}
    if road_plan is not None and road_plan.road is not None:
        r = road_plan.road
        road_xy = dict(zip(r.ids, zip(r.x, r.y, strict=True), strict=True))
    for p in plans:
        for rid, route in p.routes.items():
            if rid in route_ids:
                continue
            route_ids.append(rid)
            if route.path is not None and all(q in road_xy for q in route.path):
                pts = [road_xy[q] for q in route.path]
            else:
                pts = [(node_of(s).x, node_of(s).y) for s in route.stops if s in index]
            routes.append(
                {"id": rid, "xy": [_r1(v - o) for x, y in pts for v, o in ((x, ox), (y, oy))]}
            )
    route_index = {rid: k for k, rid in enumerate(route_ids)}
    panels = [
        _panel(p, label, index, route_index, ox, oy)
        for p, label in zip(plans, labels, strict=False)
    ]
    t_end = max([p["t_end"] for p in panels] + [0.0])
    n_uavs = len(base.uavs)
    if title is None:
        title = f"uavhitch plan — {base.planner}, {n_uavs} UAVs"
        if compare is not None:
            title += ", planned and executed"
    delivered = base.delivered
    subtitle = (
        f"{delivered} delivered, {len(base.failed)} failed, makespan "
        f"{base.makespan:,.1f} s; crs {base.crs or 'unknown'}"
    )
    if compare is not None:
        subtitle += (
            f" · executed makespan {compare.makespan:,.1f} s "
            f"({(compare.makespan / base.makespan - 1) * 100:+.1f} %)"
            if base.makespan > 0
            else f" · executed makespan {compare.makespan:,.1f} s"
        )
    return {
        "version": 1,
        "title": title,
        "subtitle": subtitle,
        "crs": base.crs,
        "origin": [ox, oy],
        "capacity": base.params.capacity,
        "t_end": t_end,
        "nodes": nodes,
        "road": road,
        "routes": routes,
        "route_ids": route_ids,
        "panels": panels,
    }


def _panel(
    plan: Plan,
    label: str,
    index: dict[str, int],
    route_index: dict[str, int],
    ox: float,
    oy: float,
) -> dict[str, Any]:
    tracks = uav_tracks(plan, locate(plan, need_lonlat=False))
    uavs = [
        {
            "id": tr.uav,
            "t": [_r3(t) for t in tr.t.tolist()],
            "x": [_r1(x - ox) for x in tr.x.tolist()],
            "y": [_r1(y - oy) for y in tr.y.tolist()],
            "s": tr.state.tolist(),
        }
        for tr in tracks
    ]
    legs: list[list[Any]] = []
    leg_start = [0]
    occ: dict[int, list[tuple[float, float, int]]] = {}
    n = len(index)
    pkg_status = [-1] * n
    pkg_time: list[float | None] = [None] * n
    pkg_uav = [-1] * n
    pkg_reason = [-1] * n
    for nid, node in plan.nodes.items():
        if node.kind == "package":
            pkg_status[index[nid]] = 2
    for u_i, u in enumerate(plan.uavs):
        for j, s in enumerate(u.subtasks):
            pkg = index[s.package] if s.package is not None else -1
            for leg in s.legs:
                if isinstance(leg, HoldLeg):
                    a = b = index[leg.at]
                    row = [1, a, b, -1, None, _r3(leg.start), _r3(leg.end), j, pkg]
                elif isinstance(leg, FlyLeg):
                    row = [0, index[leg.from_], index[leg.to], -1, None]
                    row += [_r3(leg.depart), _r3(leg.arrive), j, pkg]
                    if s.package is not None and leg.to == s.package and pkg_status[pkg] != 0:
                        pkg_status[pkg] = 0
                        pkg_time[pkg] = _r3(leg.arrive)
                        pkg_uav[pkg] = u_i
                else:
                    row = [2, index[leg.from_], index[leg.to], route_index.get(leg.route, -1)]
                    row += [_r3(leg.board), _r3(leg.depart), _r3(leg.arrive), j, pkg]
                    occ.setdefault(index[leg.from_], []).append((leg.board, leg.depart, u_i))
                legs.append(row)
        leg_start.append(len(legs))
    reasons: list[str] = []
    for f in plan.failed:
        k = index.get(f.package)
        if k is None:
            continue
        if f.reason not in reasons:
            reasons.append(f.reason)
        pkg_status[k] = 1
        pkg_reason[k] = reasons.index(f.reason)
    occ_nodes = sorted(occ)
    t_end = max([float(tr.t[-1]) for tr in tracks if tr.t.size] + [plan.makespan])
    return {
        "label": label or plan.planner,
        "planner": plan.planner,
        "executed": plan.execution is not None,
        "makespan": plan.makespan,
        "t_end": t_end,
        "n_legs": len(legs),
        "n_failed": len(plan.failed),
        "uavs": uavs,
        "uav_index": {u["id"]: k for k, u in enumerate(uavs)},
        "legs": legs,
        "leg_start": leg_start,
        "occ_nodes": occ_nodes,
        "occ": [[v for b, d, u in sorted(occ[q]) for v in (_r3(b), _r3(d), u)] for q in occ_nodes],
        "pkg_status": pkg_status,
        "pkg_time": pkg_time,
        "pkg_uav": pkg_uav,
        "pkg_reason": pkg_reason,
        "reasons": reasons,
    }


def _asset(name: str) -> str:
    return (resources.files("uavhitch") / "data" / "viewer" / name).read_text(encoding="utf-8")


def embed_json(data: Any) -> str:
    """JSON that is safe inside an HTML ``<script>`` element: ``<``, ``>``, ``&`` escaped.

    ``ensure_ascii`` also escapes U+2028/U+2029. The result parses back to ``data``.
    """
    text = json.dumps(data, ensure_ascii=True, allow_nan=False, separators=(",", ":"))
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def render_view(
    plan: Plan,
    *,
    compare: Plan | None = None,
    title: str | None = None,
) -> str:
    """The HTML text of the view (see the module docstring)."""
    data = view_data(plan, compare=compare, title=title)
    page = _asset("viewer.html")
    page = page.replace("/*__CSS__*/", _asset("viewer.css")).replace(
        "/*__JS__*/", _asset("viewer.js")
    )
    parts = page.split("__DATA__")
    if len(parts) != 2:
        raise InvalidInputError("viewer template is broken: expected one data placeholder")
    return parts[0] + embed_json(data) + parts[1]


def write_view(
    plan: Plan,
    path: str | Path,
    *,
    compare: Plan | None = None,
    title: str | None = None,
) -> Path:
    """Write the HTML view of ``plan`` (beside an executed run ``compare``) atomically."""
    target = Path(path)
    atomic_write(target, render_view(plan, compare=compare, title=title))
    logger.info("wrote the view to %s", target)
    return target
