"""Sorties benchmark (issue 15): number of sorties and schedule makespan against a lower bound
and against the naive split, and the planning time.

    python bench/sorties.py [--only katoomba|square] [--uavs 1,2,4]

Cases: examples/katoomba-700x900.geojson (defaults: fov 60°, 20–120 m) at 5- and 10-minute
endurance, one UAV; a 5 km × 5 km square (fov 90°, altitude 100 m) at 25 minutes with 1, 2
and 4 UAVs. Reserve 20 %, battery swap 2 min, multirotor defaults (10 m/s).

Measured in the same run, per case:
* **lower bound** (mission/sortie_bound.py, proven there and checked against brute force
  in tests/test_sortie_bound.py): the fewest sorties of any plan whose every flight is
  within the usable endurance U, from the vantage points' distances to home and to each
  other — the survey's length over one battery's, and the unavoidable transits out to the
  far points and back — and the least total flight time of such a plan; the makespan
  bound: that total with the at least k − N battery swaps, over N aircraft.
  (The bound of the first run, ⌈(T − o)/(U − o)⌉ from the one tour's flight T, is kept
  in the column "tour bound" for comparison; it is not a proven bound.)
* **naive split**: the same one-UAV tour cut at the last waypoint before the battery would
  run out (greedy, the same time model and budget), its sorties handed to the aircraft in
  turn (round robin), each sortie timed from its written items.
Targets: sorties ≤ 1.15 × k_lb, makespan ≤ 0.9 × naive, planning ≤ 60 s on the square.
"""
from __future__ import annotations

import argparse
import math
import platform
import sys
import tempfile
import time
from pathlib import Path


ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from plan_survey import load_terrain, plan_survey  # noqa: E402
from plan_survey.errors import EnduranceExceeded  # noqa: E402
from plan_survey.mission.flight_time import mission_flight_time  # noqa: E402
from plan_survey.mission.items import build_mission  # noqa: E402
from plan_survey.mission.sortie_bound import sortie_lower_bound  # noqa: E402
from plan_survey.mission.sorties import TIME_MODEL_MARGIN, run_costs, sortie_tour  # noqa: E402
from plan_survey.mission.types import home_pose_m  # noqa: E402
from plan_survey.models import Camera, Limits, Multirotor  # noqa: E402

SWAP_S = 120.0
RESERVE = 0.2


def square(path: Path, side_m: float = 5000.0) -> Path:
    from pyproj import Transformer
    tr = Transformer.from_crs("EPSG:32756", "EPSG:4326", always_xy=True)
    x0, y0 = 250_000.0, 6_260_000.0
    ring = [(x0, y0), (x0 + side_m, y0), (x0 + side_m, y0 + side_m), (x0, y0 + side_m),
            (x0, y0)]
    coords = [list(tr.transform(x, y)) for x, y in ring]
    import json
    path.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"role": "area"},
         "geometry": {"type": "Polygon", "coordinates": [coords]}}]}))
    return path


def greedy_runs(t_out, C, t_back, budget):
    runs, i, n = [], 0, len(t_out)
    while i < n:
        j = i
        while j + 1 < n and t_out[i] + C[j + 1] - C[i] + t_back[j + 1] <= budget:
            j += 1
        runs.append((i, j))
        i = j + 1
    return runs


def naive(plan1, vehicle, uavs):
    """The one-UAV tour cut greedily, round robin over the aircraft: (sorties, makespan)."""
    terrain, limits = plan1.terrain, plan1.limits
    tour = plan1.tours[0]
    budget = vehicle.usable_endurance_s * (1 - TIME_MODEL_MARGIN)
    t_out, C, t_back = run_costs(tour, terrain, vehicle, limits)
    runs = greedy_runs(t_out, C, t_back, budget)
    home = home_pose_m(terrain, plan1.vantage)
    d = [mission_flight_time(build_mission(sortie_tour(tour, i, j, home, vehicle), terrain,
                                           vehicle, limits), terrain, vehicle).total_s
         for i, j in runs]
    loads = [[] for _ in range(uavs)]
    for k, x in enumerate(d):
        loads[k % uavs].append(x)
    return len(d), max(sum(lst) + SWAP_S * max(len(lst) - 1, 0) for lst in loads)


def case(name, terrain, camera, limits, endurance_min, uavs_list):
    rows = []
    base = Multirotor()
    plan1 = plan_survey(terrain, camera=camera, vehicle=base, limits=limits)
    ft = mission_flight_time(plan1.missions[0], terrain, base)
    T, o = ft.total_s, ft.takeoff_s + ft.landing_s
    vehicle = base.model_copy(update={"endurance_s": endurance_min * 60.0,
                                      "reserve_fraction": RESERVE})
    U = vehicle.usable_endurance_s
    k_tour = max(1, math.ceil((T - o) / (U - o)))
    # every flight climbs to at least the lowest vantage altitude (and, on flat ground,
    # returns from at least that height): sortie_bound's docstring
    low = float(plan1.vantage.alt_m.min())
    bound = sortie_lower_bound(plan1.vantage.xy_m, terrain.launches_xy_m, vehicle, limits,
                               climb_m=low, descend_m=low if terrain.is_flat else None)
    k_lb = bound.sorties
    for uavs in uavs_list:
        lb_span = bound.makespan_s(uavs, SWAP_S)
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            plan = plan_survey(terrain, camera=camera, vehicle=vehicle, limits=limits,
                               uavs=uavs, fleet="partition", swap_s=SWAP_S)
        except EnduranceExceeded as exc:
            rows.append(f"| {name} | {endurance_min:g} | {uavs} | exit 3: {exc} "
                        f"| {k_lb if bound.reachable else 'none (out of reach)'} | | "
                        f"{k_tour} | | | | | | | | | | |")
            print(rows[-1], flush=True)
            continue
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        ss = plan.fleet.sorties
        span = max(s.start_s + s.duration_s for s in ss)
        nk, nspan = naive(plan1, vehicle, uavs)
        worst = max(s.duration_s for s in ss)
        split = plan.fleet.tours[0].notes.get("sortie_split", "one flight")
        shapes = {t.notes.get("sortie_petal_shape") for t in plan.fleet.tours} - {None}
        if split == "petals" and shapes:
            split += f" ({', '.join(sorted(shapes))})"
        rows.append(f"| {name} | {endurance_min:g} | {uavs} | {len(ss)} | {k_lb} | "
                    f"**{len(ss) / k_lb:.2f}** | {k_tour} | {split} | {nk} | {span:.0f} | "
                    f"{lb_span:.0f} | {span / lb_span:.2f} | {nspan:.0f} | "
                    f"**{span / nspan:.2f}** | {worst:.0f} / {U:.0f} | {wall:.1f} | {cpu:.1f} |")
        print(rows[-1], flush=True)
    return rows, T


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", choices=["katoomba", "square"])
    ap.add_argument("--uavs", default="1,2,4",
                    help="comma-separated fleet sizes of the square case (default 1,2,4)")
    args = ap.parse_args(argv)
    print(f"machine: {platform.machine()} {platform.processor() or ''}, python "
          f"{platform.python_version()}, {__import__('os').cpu_count()} cores")
    print("| case | endurance min | UAVs | sorties | lower bound | ratio | tour bound | split "
          "| naive sorties | makespan s | bound s | ratio | naive makespan s | ratio | "
          "longest sortie s / usable s | planning s | planning CPU s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    if args.only in (None, "katoomba"):
        t = load_terrain(ROOT / "examples" / "katoomba-700x900.geojson")
        for e in (5.0, 10.0):
            case("katoomba", t, Camera(), Limits(), e, [1])
    if args.only in (None, "square"):
        with tempfile.TemporaryDirectory() as d:
            t = load_terrain(square(Path(d) / "square.geojson"))
        case("5 km square", t, Camera(fov_deg=90.0), Limits(altitude_m=100.0), 25.0,
             [int(u) for u in args.uavs.split(",")])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
