"""Sorties within a battery's endurance: the split's dynamic programme and the assignment
against brute force; end to end, every written sortie read back from its .waypoints file
fits the usable endurance, flies within it in the simulator, the sorties visit every
vantage point exactly once, a tour that fits is written byte for byte as without an
endurance, and a vantage point out of reach is exit 3 naming it."""
from __future__ import annotations

import itertools
import json
import math
from dataclasses import replace

import numpy as np
import pytest

from plan_survey import load_terrain, plan_survey
from plan_survey.cli import main
from plan_survey.io.wpl import parse_wpl
from plan_survey.mission.flight_time import mission_flight_time
from plan_survey.mission.sorties import assign_sorties, continuous_loop_aircraft, split_runs
from plan_survey.models import Camera, Limits, Multirotor
from plan_survey.sim.fleet_runner import simulate_plan
from terrain_files import box_m, collection, feature, point, polygon, write

CAMERA = Camera(fov_deg=90.0)
LIMITS = Limits(min_alt_m=20.0, max_alt_m=40.0)


def _brute_split(t_out, C, t_back, budget):
    n = len(t_out)
    best = None
    for mask in range(1 << (n - 1)):
        starts = [0] + [k + 1 for k in range(n - 1) if mask >> k & 1]
        ends = [s - 1 for s in starts[1:]] + [n - 1]
        est = [t_out[i] + C[j] - C[i] + t_back[j] for i, j in zip(starts, ends)]
        if max(est) <= budget:
            cand = (len(est), sum(est))
            if best is None or cand < best:
                best = cand
    return best


@pytest.mark.parametrize("seed", range(12))
def test_split_is_the_fewest_then_quickest_runs(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 11))
    t_out = rng.uniform(10, 40, n)
    t_back = rng.uniform(10, 40, n)
    C = np.concatenate([[0.0], np.cumsum(rng.uniform(1, 30, n - 1))])
    budget = float(max(t_out + t_back) + rng.uniform(0, 80))
    got = split_runs(t_out, C, t_back, budget)
    runs = got.runs
    assert runs[0][0] == 0 and runs[-1][1] == n - 1
    assert all(b[0] == a[1] + 1 for a, b in zip(runs, runs[1:]))
    assert max(got.estimate_s) <= budget + 1e-9
    want = _brute_split(t_out, C, t_back, budget)
    assert (len(runs), pytest.approx(sum(got.estimate_s))) == (want[0], pytest.approx(want[1]))


def test_split_names_the_waypoint_no_run_can_hold():
    t_out = np.array([10.0, 60.0, 10.0])
    t_back = np.array([10.0, 60.0, 10.0])
    with pytest.raises(ValueError) as exc:
        split_runs(t_out, np.array([0.0, 45.0, 90.0]), t_back, 50.0)
    assert exc.value.args[0] == 1


def _brute_makespan(d, m, swap):
    best = math.inf
    for assign in itertools.product(range(m), repeat=len(d)):
        spans = []
        for u in range(m):
            ks = [d[k] for k in range(len(d)) if assign[k] == u]
            spans.append(sum(ks) + swap * max(len(ks) - 1, 0))
        best = min(best, max(spans))
    return best


@pytest.mark.parametrize("seed", range(10))
def test_assignment_is_near_the_optimal_makespan(seed):
    rng = np.random.default_rng(100 + seed)
    d = list(rng.uniform(60, 600, int(rng.integers(2, 8))))
    m, swap = int(rng.integers(1, 4)), float(rng.uniform(0, 120))
    groups = assign_sorties(d, m, swap)
    assert sorted(k for g in groups for k in g) == list(range(len(d)))
    span = max(sum(d[k] for k in g) + swap * max(len(g) - 1, 0) for g in groups)
    opt = _brute_makespan(d, m, swap)
    assert opt - 1e-9 <= span <= 4.0 / 3.0 * opt + 1e-9


def test_continuous_loop_needs_relief_aircraft():
    # on station 600 - 100 = 500 s per battery, away 100 + 200: (600 + 200) / 500 -> 2 each
    assert continuous_loop_aircraft(300.0, 100.0, 600.0, 200.0, 3) == 6
    assert continuous_loop_aircraft(300.0, 700.0, 600.0, 0.0, 1) is None
    assert continuous_loop_aircraft(300.0, 10.0, math.inf, 60.0, 2) == 2


@pytest.fixture(scope="module")
def box_path(tmp_path_factory):
    d = tmp_path_factory.mktemp("sorties")
    return write(d, collection(feature(polygon(box_m(0, 0, 300, 200)), role="area"),
                               feature(point(-10, -10), role="home")))


def _cli(box_path, out, *extra):
    return main([str(box_path), "--out", str(out), "--fov", "90", "--min-alt", "20",
                 "--max-alt", "40", "--v-hor", "8", "--quiet", *extra])


def test_sorties_fit_visit_everything_once_and_fly_within_endurance(box_path, tmp_path):
    out = tmp_path / "out"
    assert _cli(box_path, out, "--endurance-min", "3", "--reserve-pct", "20",
                "--swap-min", "1", "--uavs", "2", "--fleet", "partition") == 0
    report = json.loads((out / "report.json").read_text())
    sorties = report["sorties"]
    usable = 3 * 60 * 0.8
    assert len(sorties) > 2      # the box needs more than one flight per UAV at 3 minutes
    # every vantage point exactly once
    visited = sorted(v for s in sorties for v in s["vantage_indices"])
    assert visited == list(range(report["vantage_point_count"]))
    terrain = load_terrain(box_path)
    vehicle = Multirotor(v_hor_m_s=8.0)
    plan = plan_survey(terrain, camera=CAMERA, vehicle=vehicle, limits=LIMITS)
    vp = plan.vantage.points_m   # the same seed and input: the same vantage set
    assert len(vp) == report["vantage_point_count"]
    by_uav = {}
    for s in sorties:
        by_uav.setdefault(s["uav"], []).append(s)
        wpl = (out / s["files"][1]).read_text()
        home, items = parse_wpl(wpl)
        mission = replace(plan.missions[0], items=items, uav_id=s["uav"])
        # recomputed from the written legs, by the closed forms
        ft = mission_flight_time(mission, terrain, vehicle)
        assert ft.total_s <= usable + 1e-6, (s, ft.total_s)
        assert ft.total_s == pytest.approx(s["duration_s"], abs=0.01)
        assert s["energy_fraction"] == pytest.approx(ft.total_s / 180.0, abs=1e-3)
        # the sortie's written waypoints pass within δ of each of its vantage points
        xy = np.array([terrain.frame.to_local(it.lon_deg, it.lat_deg) for it in items
                       if it.command == 16], float)
        for v in s["vantage_indices"]:
            assert np.hypot(*(xy - vp[v, :2]).T).min() <= LIMITS.delta_m + 1e-6
        # the simulator flies it within the usable endurance (+10 %, its own physics)
        r = simulate_plan([mission], terrain, vehicle, speedup=1e6)
        assert r.per_uav_time_s[0] <= 1.10 * usable, (s, r.per_uav_time_s[0])
    # the schedule: back to back with the swap, no overlap
    for ss in by_uav.values():
        ss.sort(key=lambda s: s["index"])
        for a, b in zip(ss, ss[1:]):
            assert b["start_s"] == pytest.approx(a["start_s"] + a["duration_s"] + 60.0,
                                                 abs=1e-2)
    assert report["schedule_makespan_s"] == pytest.approx(
        max(s["start_s"] + s["duration_s"] for s in sorties), abs=1e-2)
    assert "timeline" in (out / "plan.html").read_text()


def test_a_tour_that_fits_is_written_as_without_an_endurance(box_path, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert _cli(box_path, a) == 0
    assert _cli(box_path, b, "--endurance-min", "60") == 0
    for name in ("uav-1.plan", "uav-1.waypoints"):
        assert (a / name).read_bytes() == (b / name).read_bytes()
    report = json.loads((b / "report.json").read_text())
    assert [s["index"] for s in report["sorties"]] == [1]
    assert report["sorties"][0]["files"] == ["uav-1.plan", "uav-1.waypoints"]


def test_a_vantage_point_out_of_reach_is_exit_3_naming_it(box_path, tmp_path, capsys):
    out = tmp_path / "out"
    assert _cli(box_path, out, "--endurance-min", "1", "--reserve-pct", "50") == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "vantage point" in err[0] and "endurance" in err[0]
    assert not out.exists()


@pytest.mark.parametrize("flag,value", [("--endurance-min", "0"), ("--endurance-min", "nan"),
                                        ("--reserve-pct", "100"), ("--swap-min", "-1")])
def test_bad_endurance_flags_are_exit_2(box_path, tmp_path, capsys, flag, value):
    assert _cli(box_path, tmp_path / "o", flag, value) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and flag in err[0]
