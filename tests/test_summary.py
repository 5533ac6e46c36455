"""The human summary printed after planning, checked against the plan it summarises."""
from __future__ import annotations

import dataclasses
from pathlib import Path

from plan_survey.io.summary import plan_summary, table
from view_plans import make_plan


def test_summary_states_the_plan():
    plan = make_plan(uavs=3, obstacles=True, no_fly=True, drop=2)
    text = plan_summary(plan, [Path("out/uav-1.plan"), Path("out/plan.html")])
    v = plan.vantage
    assert f"{plan.terrain.area_m2 / 1e6:.4f} km² in 1 part (2 obstacle(s), 1 no-fly zone(s))" \
        in text
    alt = f"altitude {v.alt_m.min():.1f}–{v.alt_m.max():.1f} m AGL"
    assert f"{len(v)} points (test-grid), {alt}" in text
    assert f"coverage      {100 * plan.certificate.fraction_seen:.4f} % NOT certified" in text
    rows = [ln.split() for ln in text.splitlines() if ln.strip().startswith("uav-")]
    assert len(rows) == 3
    for row, tour, m in zip(rows, plan.fleet.tours, plan.missions):
        assert row[0] == f"uav-{m.uav_id}"
        assert f"{tour.length_m:,.0f}" in row and str(len(m.items)) in row
    assert "files         2 in out/: uav-1.plan, plan.html" in text
    assert "WARNING" not in text


def test_waypoints_below_the_survey_floor_are_flagged():
    plan = make_plan(uavs=2)
    tour = plan.fleet.tours[1]
    low = [dataclasses.replace(w, alt_m=4.0) if k in (2, 5) else w
           for k, w in enumerate(tour.waypoints)]
    fleet = dataclasses.replace(plan.fleet, tours=[plan.fleet.tours[0],
                                                   dataclasses.replace(tour, waypoints=low)])
    text = plan_summary(dataclasses.replace(plan, fleet=fleet))
    warn = [ln for ln in text.splitlines() if "WARNING" in ln]
    assert warn == [("  WARNING       uav-2: 2 waypoint(s) below --min-alt 20 m AGL "
                     "(lowest 4.0 m AGL)")]


def test_table_aligns_columns():
    lines = table(["a", "bb", "n"], [["xxx", "y", "1"], ["z", "wwww", "100"]], right=(2,))
    assert len({len(ln) for ln in lines}) == 1
    assert [ln.rindex(ln.split()[-1][-1]) for ln in lines] == [len(lines[0]) - 1] * 3
