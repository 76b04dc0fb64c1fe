"""A second, independent check of the plan-format rules (plan-format.md, rules 1-9).

Written for the planning tests from the format's page alone; :mod:`uavhitch.verify`
is the project's checker, this one only double-checks the planners' output.
"""

from __future__ import annotations

import math
from typing import Any

TOL = 1e-6


def plan_rule_violations(plan: dict[str, Any]) -> list[str]:
    """Every broken rule of a plan's JSON form (empty when valid)."""
    out: list[str] = []
    p = plan["params"]
    speed, budget, mode, cap = p["uav_speed"], p["flight_budget"], p["budget_mode"], p["capacity"]
    nodes, routes = plan["nodes"], plan["routes"]

    def close(a: float, b: float) -> bool:
        return abs(a - b) <= max(TOL * abs(b), TOL)

    def dist(a: str, b: str) -> float:
        return math.hypot(nodes[a]["x"] - nodes[b]["x"], nodes[a]["y"] - nodes[b]["y"])

    packages = [n for n, v in nodes.items() if v["kind"] == "package"]
    seen: dict[str, int] = {}
    occ: dict[str, list[tuple[float, float, str]]] = {}
    ends = []
    for u in plan["uavs"]:
        prev_end, prev_at = -math.inf, None
        for k, s in enumerate(u["subtasks"]):
            w = f"{u['id']} subtask {k}"
            ends.append(s["end"])
            if s["package"] is not None:
                seen[s["package"]] = seen.get(s["package"], 0) + 1
            if s["start"] < prev_end - TOL:  # rule 2
                out.append(f"{w}: starts before the previous one ended")
            if prev_at is not None and s["depot_from"] != prev_at:
                out.append(f"{w}: starts at {s['depot_from']}, previous ended at {prev_at}")
            prev_end, prev_at = s["end"], s["depot_to"]
            at, t = s["depot_from"], s["start"]
            out_f = back_f = 0.0
            visited = s["package"] is None
            for j, leg in enumerate(s["legs"]):  # rule 3
                kind = leg["kind"]
                frm = leg["at"] if kind == "hold" else leg["from"]
                begin = {"fly": "depart", "hold": "start", "ride": "board"}[kind]
                if frm != at or leg[begin] < t - TOL:
                    out.append(f"{w} leg {j}: does not chain ({frm}@{leg[begin]} after {at}@{t})")
                if kind == "fly":  # rule 4
                    ft = dist(leg["from"], leg["to"]) / speed
                    if not close(leg["arrive"] - leg["depart"], ft):
                        out.append(f"{w} leg {j}: flight time wrong")
                    if visited:
                        back_f += ft
                    else:
                        out_f += ft
                    at, t = leg["to"], leg["arrive"]
                elif kind == "hold":  # rule 5
                    if nodes[leg["at"]]["kind"] != "interchange" or leg["end"] < leg["start"] - TOL:
                        out.append(f"{w} leg {j}: bad hold")
                    t = leg["end"]
                else:  # rule 6
                    r = routes[leg["route"]]
                    st = r["stops"]
                    if (
                        leg["from"] not in st
                        or leg["to"] not in st
                        or st.index(leg["to"]) <= st.index(leg["from"])
                    ):
                        out.append(f"{w} leg {j}: ride stops not in order on {leg['route']}")
                    else:
                        dt = r["times"][st.index(leg["to"])] - r["times"][st.index(leg["from"])]
                        if not close(leg["arrive"] - leg["depart"], dt):
                            out.append(f"{w} leg {j}: ride time wrong")
                    wait = nodes[leg["from"]]["wait"]
                    if leg["depart"] - leg["board"] < wait - max(TOL * wait, TOL):
                        out.append(f"{w} leg {j}: waited less than W")
                    occ.setdefault(leg["from"], []).append((leg["board"], leg["depart"], u["id"]))
                    at, t = leg["to"], leg["arrive"]
                if at == s["package"]:
                    visited = True
            if s["legs"] and (at != s["depot_to"] or not close(t, s["end"])):
                out.append(f"{w}: last leg ends at {at}@{t}, not {s['depot_to']}@{s['end']}")
            if not visited:
                out.append(f"{w}: never reaches its package")
            total = out_f + back_f  # rule 7
            if s["package"] is None:
                if total > budget * (1 + TOL):
                    out.append(f"{w}: reposition flies {total} > {budget}")
            elif mode == "per_leg":
                if out_f > budget / 2 * (1 + TOL) or back_f > budget / 2 * (1 + TOL):
                    out.append(f"{w}: per-leg flight {out_f}/{back_f} > {budget / 2}")
            elif total > budget * (1 + TOL):
                out.append(f"{w}: round-trip flight {total} > {budget}")
    failed = [f["package"] for f in plan["failed"]]
    for g in packages:  # rule 1
        n = seen.get(g, 0) + failed.count(g)
        if n != 1:
            out.append(f"package {g} appears {n} times")
    for f in plan["failed"]:
        if not f["reason"]:
            out.append(f"failure of {f['package']} without a reason")
    for i, ivs in occ.items():  # rule 8: sweep, ends before starts at equal times
        ev = sorted(
            [(s + TOL, 1) for s, e, _ in ivs if e - s > 2 * TOL]
            + [(e - TOL, -1) for s, e, _ in ivs if e - s > 2 * TOL]
        )
        cur = 0
        for _, d in ev:
            cur += d
            if cur > cap:
                out.append(f"interchange {i}: {cur} UAVs at once > capacity {cap}")
                break
    m = plan["metrics"]  # rule 9
    if not close(m["makespan"], max(ends) if ends else 0.0):
        out.append("makespan wrong")
    if m["delivered"] != sum(seen.values()) or m["failed"] != len(plan["failed"]):
        out.append("delivered/failed counts wrong")
    return out
