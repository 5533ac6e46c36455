"""Path safety: unsafe legs before and after the repair, and what safety costs.

    python bench/path_safety.py [--quick] [--repeats N] [--only NAME] [--fixed-wing-blocks]

For the shipped examples and ten seeded random urban blocks with a no-fly strip, plans each
case twice from the same vantage set and seed: with the path repair off (today's tour planners
alone; the path certificate still judges the written missions) and on. Prints the unsafe legs
before and after (target after: 0), and the cost of safety as ratios measured in this run:
mission time (sum over UAVs of the planned tour time) and planning time, repaired over
unrepaired (targets: mission time <= 1.10x on the urban examples, planning time <= 1.5x).
``--fixed-wing-blocks`` adds the random blocks flown by the default fixed wing (not urban
examples: reported, outside the target's summary).

Planning time is measured twice per run: CPU time of this process (``time.process_time``,
user + system of all its threads; the pipeline runs in-process, no child processes) and wall
time. On a shared machine the CPU ratio is the one to read: the wall ratio moves with the
load. With ``--repeats N`` each case is planned N times each way, the two modes alternating
(unrepaired first on odd repeats, repaired first on even ones), and the medians are compared.
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
from shapely.geometry import box

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from plan_survey import load_terrain  # noqa: E402
from plan_survey.errors import PlanSurveyError  # noqa: E402
from plan_survey.mission.tours.fixedwing.dtsp import clear_etsp_memo  # noqa: E402
from plan_survey.models import Camera, FixedWing, Limits, Multirotor  # noqa: E402
from plan_survey.pipeline import plan_survey  # noqa: E402
from plan_survey.terrain.frame import LocalFrame  # noqa: E402
from plan_survey.terrain.model import Obstacle, Terrain  # noqa: E402

LOW = dict(camera=Camera(fov_deg=90), limits=Limits(max_alt_m=60))


def random_block(seed: int) -> Terrain:
    """A 240 m x 180 m block with 6-10 buildings 6-36 m tall and a no-fly strip across it
    (a gap at one end), home at the south-west corner."""
    rng = np.random.default_rng(seed)
    frame = LocalFrame.for_lonlat_bounds(150.31, -33.71, 150.31, -33.71)
    area = box(0, 0, 240, 180)
    x_strip = float(rng.uniform(90, 150))
    gap_south = bool(rng.integers(2))
    strip = box(x_strip, 25 if gap_south else 0, x_strip + 10, 180 if gap_south else 155)
    obstacles = []
    while len(obstacles) < int(rng.integers(6, 11)):
        w, h = rng.uniform(10, 30, 2)
        x, y = rng.uniform(5, 235 - w), rng.uniform(5, 175 - h)
        fp = box(x, y, x + w, y + h)
        if fp.distance(strip) < 8 or any(fp.distance(o.footprint) < 8 for o in obstacles):
            continue
        if fp.distance(box(0, 0, 15, 15)) < 8:
            continue
        obstacles.append(Obstacle(footprint=fp, top=fp, height_m=float(rng.uniform(6, 36)),
                                  feature_index=len(obstacles)))
    return Terrain(source=f"random-block-{seed}", frame=frame, areas=[area],
                   home_xy_m=(5.0, 5.0), obstacles=tuple(obstacles), no_fly=(strip,))


def cases(quick: bool, fixed_wing_blocks: bool = False):
    urban = load_terrain(str(ROOT / "examples" / "urban-block.geojson"))
    out = [("urban-block --fov 90 --max-alt 60", urban, dict(LOW), True),
           ("urban-block (defaults)", urban, {}, True),
           ("urban-block 2 UAVs shared loop, low", urban, dict(LOW, uavs=2), True),
           ("urban-block 2 UAVs partition, low", urban, dict(LOW, uavs=2, fleet="partition"),
            True)]
    if not quick:
        out += [("thesis-occlusion-20x20", load_terrain(
                    str(ROOT / "examples" / "thesis-occlusion-20x20.geojson")),
                 dict(camera=Camera(fov_deg=90),
                      limits=Limits(min_alt_m=4, max_alt_m=30, delta_m=0.2, separation_m=1,
                                    clearance_m=0.5),
                      vehicle=Multirotor(v_hor_m_s=1.2, a_hor_m_s2=1.2, v_ver_m_s=0.5,
                                         a_ver_m_s2=0.5)), False),
                ("mountain-jacksboro (DEM)", load_terrain(
                    str(ROOT / "examples" / "mountain-jacksboro.geojson"),
                    dem_path=str(ROOT / "examples" / "jacksboro-dem.tif")), {}, False),
                ("urban-block fixed wing", urban, dict(vehicle=FixedWing()), False)]
    blocks = range(3) if quick else range(10)
    for s in blocks:
        for uavs, fleet in ((1, "shared-loop"), (2, "partition"), (2, "shared-loop")):
            out.append((f"random block {s}, {uavs} UAV {fleet}", random_block(s),
                        dict(LOW, uavs=uavs, fleet=fleet), True))
    if fixed_wing_blocks:   # not urban examples: outside the 1.10x target's median and max
        out += [(f"random block {s}, fixed wing", random_block(s), dict(vehicle=FixedWing()),
                 False) for s in blocks]
    return out


def run(terrain, kw, repair: bool):
    """(plan or None, CPU s, wall s, error or None) of one in-process planning."""
    clear_etsp_memo()   # neither mode may reuse the other's ETSP orders
    c0, t0 = time.process_time(), time.perf_counter()
    try:
        plan = plan_survey(terrain, repair_paths=repair, require_safe_path=False, **kw)
    except PlanSurveyError as exc:
        return None, time.process_time() - c0, time.perf_counter() - t0, str(exc)
    return plan, time.process_time() - c0, time.perf_counter() - t0, None


def run_both(terrain, kw, repeats: int):
    """Both modes ``repeats`` times, alternating which goes first: (raw plan, repaired plan,
    median CPU s raw, repaired, median wall s raw, repaired, error)."""
    cpu = {False: [], True: []}
    wall = {False: [], True: []}
    plans = {}
    for r in range(repeats):
        for repair in ((False, True) if r % 2 == 0 else (True, False)):
            plan, c, w, err = run(terrain, kw, repair)
            if plan is None:
                return None, None, 0, 0, 0, 0, err
            plans[repair] = plan
            cpu[repair].append(c)
            wall[repair].append(w)
    return (plans[False], plans[True], float(np.median(cpu[False])),
            float(np.median(cpu[True])), float(np.median(wall[False])),
            float(np.median(wall[True])), None)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="urban example and 3 random blocks")
    ap.add_argument("--repeats", type=int, default=1,
                    help="plan each case this many times each way; medians compared")
    ap.add_argument("--only", default=None, help="only the cases whose name contains this")
    ap.add_argument("--fixed-wing-blocks", action="store_true",
                    help="also the random blocks flown by the default fixed wing")
    args = ap.parse_args()
    print(f"machine: {platform.node()} {platform.machine()} python {platform.python_version()}")
    print(f"load average at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())}; "
          f"repeats {args.repeats}")
    print(f"{'case':44s} {'unsafe before':>13s} {'after':>6s} {'min clr m':>9s} "
          f"{'mission x':>9s} {'planning x CPU':>14s} {'wall':>6s} {'CPU s raw/fix':>13s}")
    mt_ratios, pt_ratios, after_total, before_total = [], [], 0, 0
    all_pt = []
    chosen = [c for c in cases(args.quick, args.fixed_wing_blocks)
              if not args.only or args.only in c[0]]
    warmed = set()
    for name, terrain, kw, urban in chosen:   # numba compilation and imports, per vehicle
        kind = type(kw.get("vehicle", Multirotor())).__name__
        if kind not in warmed:
            warmed.add(kind)
            run(terrain, kw, False)
    for name, terrain, kw, urban in chosen:
        raw, fixed, c_raw, c_fix, w_raw, w_fix, err = run_both(terrain, kw,
                                                               max(1, args.repeats))
        if raw is None or fixed is None:
            print(f"{name:44s} error: {err}")
            continue
        before = len(raw.path_safety.violations)
        after = len(fixed.path_safety.violations)
        before_total += before
        after_total += after
        mt = sum(t.time_s for t in fixed.tours) / sum(t.time_s for t in raw.tours)
        pt = c_fix / c_raw
        all_pt.append(pt)
        if urban:
            mt_ratios.append(mt)
            pt_ratios.append(pt)
        print(f"{name:44s} {before:13d} {after:6d} {fixed.path_safety.min_clearance_m:9.2f} "
              f"{mt:9.3f} {pt:14.3f} {w_fix / w_raw:6.3f} {c_raw:6.1f}/{c_fix:<6.1f}",
              flush=True)
    print(f"unsafe legs: {before_total} before, {after_total} after (target 0)")
    if mt_ratios:
        print(f"urban cases: mission time repaired/unrepaired median {np.median(mt_ratios):.3f}, "
              f"max {max(mt_ratios):.3f} (target <= 1.10); planning time median "
              f"{np.median(pt_ratios):.3f}, max {max(pt_ratios):.3f} (CPU; target <= 1.5)")
    if all_pt:
        print(f"all cases: planning time (CPU) max {max(all_pt):.3f}")


if __name__ == "__main__":
    main()
