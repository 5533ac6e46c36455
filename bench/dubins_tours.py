"""Fixed-wing Dubins tour benchmark (issue 4). One command:

    /work/venv/bin/python bench/dubins_tours.py [--dtspn DIR] [--limit K] [--planners a,b]
                                               [--skip-dtspn] [--skip-example] [--scaling 100,1000]

1. DTSPN: the 600 instances of ``../shared/benchmarks/dtspn`` (ρ = 1, rows ``x y radius``,
   bounds LB/UB in OptimalDTSPN.csv, matched by type, n, number and δ). For each planner
   L/UB per instance, its median and maximum by n. ``auto`` = the shortest of alternating,
   spiral, csa and best on the instance. Every tour is checked to pass within each region
   (by sampling); any L < LB or any missed region is a bug and makes the exit status 1.
2. The 700 m × 900 m example (examples/katoomba-700x900.geojson, lattice vantage set at
   100 m AGL, 60° camera): length, sharp turns (heading change > 90° within 2ρ) and
   planning time for SA, AA, GA, GWO, CSA, best and auto, at two turn radii.
3. ``--scaling``: planning time per planner on uniform random points (700 × 900 m, ρ = 20 m)
   and the growth exponent between consecutive sizes.
"""
from __future__ import annotations

import argparse
import csv
import glob
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.dirname(HERE))

from dtspn_baselines import ga_cycle, gwo_cycle

from plan_survey.mission.tours.fixedwing import dubins
from plan_survey.mission.tours.fixedwing import planners as T

CYCLE = {
    "alternating": T.alternating_cycle,
    "spiral": T.spiral_cycle,
    "csa": T.csa_cycle,
    "best": T.best_cycle,
    "ga": ga_cycle,
    "gwo": gwo_cycle,
}
AUTO_OF = ("alternating", "spiral", "csa", "best")


def sample_cycle(poses, rho, step):
    out = []
    k = len(poses)
    for j in range(k):
        p = dubins.shortest_path(poses[j], poses[(j + 1) % k], rho)
        out.append(p.sample(step, include_end=False) if p.length_m > 0 else poses[j:j + 1])
    return np.vstack(out)


def missed_regions(res, centres, radii, rho):
    from scipy.spatial import cKDTree
    samp = sample_cycle(res.poses, rho, rho / 20)
    d, _ = cKDTree(samp[:, :2]).query(centres)
    return np.flatnonzero(d > radii * (1 + 1e-9) + 1e-9)


def load_dtspn(root):
    rows = list(csv.DictReader(open(os.path.join(root, "OptimalDTSPN.csv"))))
    bounds = {(r["Type"], int(r["n"]), int(r["Number"]), float(r["delta"])):
              (float(r["LB"]), float(r["UB"])) for r in rows}
    out = []
    for f in sorted(glob.glob(os.path.join(root, "instances", "dtspn-*.txt"))):
        n, num, d, t = os.path.basename(f)[6:-4].split("-")
        key = ("Uniform" if t == "1" else "Variable", int(n), int(num), int(d) / 100)
        out.append((os.path.basename(f), key, np.loadtxt(f), *bounds[key]))
    return out


def run_dtspn(args, planners):
    inst = load_dtspn(args.dtspn)
    if args.limit:
        # a stratified subset: every k-th instance, so every n is represented
        step = max(1, len(inst) // args.limit)
        inst = inst[::step][:args.limit]
    print(f"## DTSPN: {len(inst)} instances from {args.dtspn}, rho = 1")
    ratios = {p: {} for p in planners + ["auto"]}
    times = {p: 0.0 for p in planners}
    bugs = []
    t_all = time.perf_counter()
    for name, key, a, LB, UB in inst:
        c, r = a[:, :2], a[:, 2]
        n = key[1]
        lens = {}
        for p in planners:
            t0 = time.perf_counter()
            res = CYCLE[p](c, r, 1.0, seed=0)
            times[p] += time.perf_counter() - t0
            L = res.length_m
            lens[p] = L
            if L < LB - 1e-6:
                bugs.append(f"{name} {p}: L {L:.4f} < LB {LB:.4f}")
            miss = missed_regions(res, c, r, 1.0)
            if len(miss):
                bugs.append(f"{name} {p}: regions {list(miss)} not visited")
            ratios[p].setdefault(n, []).append(L / UB)
        auto = [lens[p] for p in AUTO_OF if p in lens]
        if auto:
            ratios["auto"].setdefault(n, []).append(min(auto) / UB)
    wall = time.perf_counter() - t_all
    ns = sorted({k[1] for _, k, *_ in inst})
    print("\nL/UB median (max) by n")
    print("| planner | " + " | ".join(f"n={n}" for n in ns) + " | all | time s |")
    print("|---" * (len(ns) + 3) + "|")
    for p in planners + ["auto"]:
        if not ratios[p]:
            continue
        cells = []
        allv = []
        for n in ns:
            v = np.array(ratios[p].get(n, [np.nan]))
            allv.extend(v.tolist())
            cells.append(f"{np.median(v):.3f} ({v.max():.3f})")
        allv = np.array(allv)
        tt = times.get(p, sum(times[q] for q in AUTO_OF if q in times))
        print(f"| {p} | " + " | ".join(cells) + f" | {np.median(allv):.3f} ({allv.max():.3f}) | {tt:.1f} |")
    print(f"\nwall time {wall:.1f} s; bugs (L < LB or region missed): {len(bugs)}")
    for b in bugs[:20]:
        print("  BUG", b)
    if ratios["auto"]:
        allv = np.concatenate([np.array(v) for v in ratios["auto"].values()])
        print(f"auto: median L/UB {np.median(allv):.3f} (target <= 1.10), "
              f"max {allv.max():.3f} (target <= 1.5)")
    return not bugs


def _tour_planners():
    from plan_survey.models import FixedWing, Limits  # noqa: F401

    def wrap(cycle_fn, name):
        return T.make_planner(cycle_fn, name)

    return {"SA": T.plan_spiral, "AA": T.plan_alternating, "GA": wrap(ga_cycle, "ga"),
            "GWO": wrap(gwo_cycle, "gwo"), "CSA": T.plan_csa, "best": T.plan_best,
            "auto": T.plan_auto}


def run_example(args):
    from plan_survey.io.geojson_in import load_terrain
    from plan_survey.mission.vantage.lattice import lattice_vantage_set
    from plan_survey.models import Camera, FixedWing, Limits

    path = os.path.join(os.path.dirname(HERE), "examples", "katoomba-700x900.geojson")
    ter = load_terrain(path)
    lim = Limits(altitude_m=100.0)
    vs = lattice_vantage_set(ter, Camera(fov_deg=60.0), lim, seed=0)
    pts = vs.points_m
    home = np.array([ter.home.x, ter.home.y, 100.0])
    print(f"\n## 700 m x 900 m example: {len(pts)} lattice vantage points at 100 m AGL "
          f"(60 deg camera), delta = {lim.delta_m} m")
    ok = True
    for veh in (FixedWing(speed_m_s=18.0, bank_deg=30.0), FixedWing(speed_m_s=12.0, turn_radius_m=20.0)):
        rho = veh.min_turn_radius_m
        print(f"\nrho = {rho:.1f} m ({veh.speed_m_s:.0f} m/s)")
        print("| planner | length m | sharp turns | waypoints | status | time s |")
        print("|---|---|---|---|---|---|")
        res = {}
        for name, fn in _tour_planners().items():
            t0 = time.perf_counter()
            t = fn(pts, home, veh, lim, seed=0, home_heading_rad=0.0)
            dt = time.perf_counter() - t0
            res[name] = t
            ok &= t.status.value == "exact"
            print(f"| {name} | {t.length_m:.0f} | {t.notes['sharp_turns']} | {len(t.waypoints)} "
                  f"| {t.status} | {dt:.2f} |")
        print(f"CSA shorter than SA: {res['CSA'].length_m < res['SA'].length_m}; "
              f"CSA fewer sharp turns than AA: "
              f"{res['CSA'].notes['sharp_turns'] < res['AA'].notes['sharp_turns']}")
    return ok


def run_scaling(args):
    from plan_survey.models import FixedWing, Limits
    sizes = [int(s) for s in args.scaling.split(",")]
    veh = FixedWing(speed_m_s=12.0, turn_radius_m=20.0)
    lim = Limits(altitude_m=100.0)
    names = ["alternating", "spiral", "csa", "best", "auto"]
    fns = dict(T.FIXED_WING_PLANNERS, auto=T.plan_auto)
    print("\n## scaling (uniform random points in 700 x 900 m, rho = 20 m)")
    print("| n | " + " | ".join(f"{p} s" for p in names) + " |")
    print("|---" * (len(names) + 1) + "|")
    prev = None
    for n in sizes:
        rng = np.random.default_rng(n)
        pts = np.column_stack([rng.uniform(0, 700, n), rng.uniform(0, 900, n), np.full(n, 100.0)])
        home = np.array([0.0, 0.0, 100.0])
        row = []
        for p in names:
            t0 = time.perf_counter()
            # each planner from a cold ETSP memo (auto shares one ETSP order internally)
            T.dtsp.clear_etsp_memo()
            fns[p](pts, home, veh, lim)
            row.append(time.perf_counter() - t0)
        ex = ""
        if prev is not None:
            ex = " exponents: " + ", ".join(
                f"{p} {math.log(b / a) / math.log(n / prev[0]):.2f}" for p, a, b in zip(names, prev[1], row))
        print(f"| {n} | " + " | ".join(f"{v:.2f}" for v in row) + f" |{ex}")
        prev = (n, row)
    return True


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dtspn", default=os.environ.get(
        "DTSPN_DIR", os.path.join(os.path.dirname(HERE), "..", "shared", "benchmarks", "dtspn")))
    ap.add_argument("--limit", type=int, default=0, help="use a stratified subset of K instances")
    ap.add_argument("--planners", default="alternating,spiral,csa,best,ga,gwo")
    ap.add_argument("--skip-dtspn", action="store_true")
    ap.add_argument("--skip-example", action="store_true")
    ap.add_argument("--scaling", default="", help="comma-separated sizes, e.g. 100,1000")
    args = ap.parse_args(argv)
    planners = [p for p in args.planners.split(",") if p]
    ok = True
    t0 = time.perf_counter()
    if not args.skip_dtspn:
        ok &= run_dtspn(args, planners)
    if not args.skip_example:
        ok &= run_example(args)
    if args.scaling:
        ok &= run_scaling(args)
    print(f"\ntotal {time.perf_counter() - t0:.1f} s; {'OK' if ok else 'FAILED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
