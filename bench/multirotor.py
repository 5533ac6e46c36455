"""Multirotor tours benchmark: SOM-Bézier against TOS, 3DAA and EA, and planning-time growth.

One UAV over an external target list (Faigl & Váňa CETSP-Bézier format: one target per
line, ``x y z`` metres; extra columns ignored, ``#`` comments allowed), starting and
ending at rest at the first target:

    python bench/multirotor.py --instance bench/instances/rand10_20x20.txt \\
        [--v-hor 1.2 --a-hor 1.2 --v-ver 0.5 --a-ver 0.5 --delta 0.5]

prints ``mission_time_s=… planning_time_s=…`` on its last line. planning_time_s is the
wall time of ``plan_som`` once the numba kernels are loaded (their one-time compilation,
cached on disk after the first run, is printed separately as ``jit_warmup_s``). The
neighbourhood is the whole δ-ball (``--ball-fraction 1``, the CETSP definition the C++
solver uses); the product's default keeps waypoints within 0.75 δ for the autopilot's
acceptance radius.

Without ``--instance``: the built-in comparison (thesis 20 m × 20 m occlusion scenario and
urban block, vantage sets from the pipeline with Table 5.4 parameters; the shipped random
instances; a 200-point random set; 1 and 2 UAVs; each row also gives a lower bound on any
tour's time, ``bound_s``, from ``plan_survey.mission.tours.multirotor.time_bound``), then planning time against n with the
growth exponent and the peak memory of a 1,000-point run (in a child process).
"""
from __future__ import annotations

import argparse
import json
import math
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

from plan_survey.mission import fleet  # noqa: E402
from plan_survey.mission.tours.multirotor.som import plan_som, plan_tos  # noqa: E402
from plan_survey.mission.tours.multirotor.time_bound import tour_time_lower_bound  # noqa: E402
from plan_survey.models import Limits, Multirotor  # noqa: E402
from plan_survey.mission.types import home_pose_m  # noqa: E402

TABLE_5_4 = dict(v_hor_m_s=1.2, a_hor_m_s2=1.2, v_ver_m_s=0.5, a_ver_m_s2=0.5)
INSTANCES = HERE / "instances"


def read_targets(path) -> np.ndarray:
    rows = []
    for line in Path(path).read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        vals = line.replace(",", " ").split()
        rows.append([float(v) for v in vals[:3]])
    arr = np.asarray(rows, float)
    if arr.ndim != 2 or arr.shape[1] != 3 or len(arr) < 1:
        raise SystemExit(f"{path}: expected lines of 'x y z'")
    return arr


def limits_for(delta_m: float) -> Limits:
    # c1 > 2δ and c2 > δ are the model's rules; the tour itself only uses δ
    return Limits(min_alt_m=0.1, max_alt_m=1e4, delta_m=delta_m,
                  separation_m=2 * delta_m + 0.5, clearance_m=delta_m + 0.25)


def warm_up(vehicle) -> float:
    t = time.perf_counter()
    plan_som(np.array([[3.0, 0, 1], [0, 3.0, 2], [3.0, 3.0, 1]]), np.zeros(3), vehicle,
             limits_for(0.5))
    return time.perf_counter() - t


def run_instance(args) -> None:
    veh = Multirotor(v_hor_m_s=args.v_hor, a_hor_m_s2=args.a_hor, v_ver_m_s=args.v_ver,
                     a_ver_m_s2=args.a_ver)
    targets = read_targets(args.instance)
    jit = warm_up(veh)
    lim = limits_for(args.delta)
    t0 = time.perf_counter()
    tour = plan_som(targets[1:], targets[0], veh, lim, seed=args.seed,
                    ball_fraction=args.ball_fraction, z_monotone=not args.free_altitude)
    dt = time.perf_counter() - t0
    print(f"targets={len(targets)} length_m={tour.length_m:.2f} status={tour.status} "
          f"jit_warmup_s={jit:.2f}")
    print(f"mission_time_s={tour.time_s:.3f} planning_time_s={dt:.3f}")


# ---------------------------------------------------------------------- built-in runs

def make_instances() -> None:
    """Write the seeded random instances (the generator is this function)."""
    INSTANCES.mkdir(exist_ok=True)
    specs = [("rand10_20x20", 10, 20.0, 1), ("rand30_60x60", 30, 60.0, 2),
             ("rand10_20x20_cube", 10, 20.0, 3), ("rand30_60x60_cube", 30, 60.0, 4),
             ("rand200_200x200", 200, 200.0, 5)]
    for name, n, side, seed in specs:
        rng = np.random.default_rng(seed)
        zmax = side if name.endswith("cube") else side / 4
        pts = np.column_stack([rng.uniform(0, side, (n, 2)), rng.uniform(0, zmax, n)])
        head = (f"# {n} random targets, x,y uniform in [0,{side:g}] m, z uniform in "
                f"[0,{zmax:g}] m, numpy default_rng({seed}); first target = start\n")
        (INSTANCES / f"{name}.txt").write_text(
            head + "".join(f"{x:.4f} {y:.4f} {z:.4f}\n" for x, y, z in pts))


def scenario_points(name: str):
    """Vantage set of an example terrain with Table 5.4 parameters (α = 90°, H_min 4 m,
    c1 1 m, c2 0.5 m, δ 0.4 m: c1 > 2δ), and its home pose."""
    from plan_survey import pipeline
    from plan_survey.io.geojson_in import load_terrain
    from plan_survey.models import Camera
    lim = Limits(min_alt_m=4, max_alt_m=120, delta_m=0.4, separation_m=1.0, clearance_m=0.5)
    cam = Camera(fov_deg=90)
    ter = load_terrain(HERE.parent / "examples" / name)
    vs = pipeline.generate_vantage_set(ter, cam, lim)
    vs, cert = pipeline.certify_and_repair(vs, ter, cam, lim)
    return vs.points_m, home_pose_m(ter, vs), lim


def _timed(fn, *a, **k):
    t = time.perf_counter()
    out = fn(*a, **k)
    return out, time.perf_counter() - t


def compare(name, pts, home, lim, veh, out, ea_budget_s):
    from multirotor_baselines import plan_3daa, plan_ea

    planners = {
        "som": lambda p, h, v, lim_, seed=0: plan_som(p, h, v, lim_, seed=seed),
        "tos": plan_tos,
        "3daa": plan_3daa,
        "ea": lambda p, h, v, lim_, seed=0: plan_ea(p, h, v, lim_, seed=seed,
                                                 time_budget_s=ea_budget_s),
    }
    row = {"scenario": name, "n": int(len(pts))}
    # no trajectory of any planner can be faster than this (plan_survey.mission.tours.multirotor.time_bound)
    bound = tour_time_lower_bound(pts, home, veh, lim.delta_m)
    row["bound_s"] = round(bound.time_s, 2)
    row["bound_exact_cycle"] = bound.exact_cycle
    for key, fn in planners.items():
        tour, dt = _timed(fn, pts, home, veh, lim, seed=0)
        row[f"{key}_s"] = round(tour.time_s, 2)
        row[f"{key}_plan_s"] = round(dt, 3)
    # two UAVs: shared loop revisit period and partition makespan (SOM-Bézier), and the
    # partition makespan of each baseline
    som1 = plan_som(pts, home, veh, lim)
    sl = fleet.shared_loop(som1, 2, veh, lim)
    row["som_2uav_revisit_s"] = round(sl.revisit_period_s, 2)
    for key, fn in planners.items():
        if key == "ea" and len(pts) > 60:
            continue          # EA per part × candidates: minutes at 200 points
        fp, dt = _timed(fleet.partition, pts, home, 2, fn, veh, lim, 0)
        row[f"{key}_2uav_makespan_s"] = round(max(t.time_s for t in fp.tours), 2)
    for key in ("som", "3daa", "ea"):
        row[f"{key}/tos"] = round(row[f"{key}_s"] / row["tos_s"], 3)
    row["som/ea"] = round(row["som_s"] / row["ea_s"], 3)
    row["bound/tos"] = round(bound.time_s / row["tos_s"], 3)
    row["som/bound"] = round(row["som_s"] / bound.time_s, 3)
    out.append(row)
    print(json.dumps(row), flush=True)


def scaling_child(n: int) -> None:
    veh = Multirotor(**TABLE_5_4)
    rng = np.random.default_rng(100 + n)
    side = 20.0 * math.sqrt(n / 10.0)         # constant density: 10 points per 400 m²
    pts = np.column_stack([rng.uniform(0, side, (n, 2)), rng.uniform(0, side / 4, n)])
    warm_up(veh)
    rss0 = _vm_hwm_kib()
    tour, dt = _timed(plan_som, pts[1:], pts[0], veh, limits_for(0.5))
    rss1 = _vm_hwm_kib()
    print(json.dumps({"n": n, "planning_time_s": round(dt, 3), "mission_time_s":
                      round(tour.time_s, 1), "peak_rss_mib": round(rss1 / 1024, 1),
                      "peak_rss_before_planning_mib": round(rss0 / 1024, 1)}))


def _vm_hwm_kib() -> float:
    """Peak resident set of this process (kB) from /proc (ru_maxrss survives exec)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return float(line.split()[1])
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def builtin(args) -> None:
    veh = Multirotor(**TABLE_5_4)
    print(f"jit_warmup_s={warm_up(veh):.2f}")
    rows = []
    for name in ("thesis-occlusion-20x20.geojson", "urban-block.geojson"):
        pts, home, lim = scenario_points(name)
        compare(name, pts, home, lim, veh, rows, args.ea_budget)
    for f in sorted(INSTANCES.glob("*.txt")):
        tg = read_targets(f)
        compare(f.name, tg[1:], tg[0], limits_for(0.5), veh, rows, args.ea_budget)
    keys = ["som/tos", "3daa/tos", "ea/tos", "som/ea", "bound/tos", "som/bound"]
    geo = {k: round(float(np.exp(np.mean(np.log([r[k] for r in rows])))), 3) for k in keys}
    print("geomean_ratios " + json.dumps(geo))
    if args.no_scaling:
        return
    res = []
    for n in args.sizes:
        p = subprocess.run([sys.executable, __file__, "--scaling-child", str(n)],
                           capture_output=True, text=True, check=True)
        r = json.loads(p.stdout.strip().splitlines()[-1])
        res.append(r)
        print(json.dumps(r), flush=True)
    ns = np.array([r["n"] for r in res], float)
    ts = np.array([r["planning_time_s"] for r in res], float)
    big = ns >= 100
    slope = (float(np.polyfit(np.log(ns[big]), np.log(ts[big]), 1)[0]) if big.sum() >= 2
             else math.nan)
    print(f"growth_exponent(n>=100)={slope:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instance")
    ap.add_argument("--v-hor", type=float, default=TABLE_5_4["v_hor_m_s"])
    ap.add_argument("--a-hor", type=float, default=TABLE_5_4["a_hor_m_s2"])
    ap.add_argument("--v-ver", type=float, default=TABLE_5_4["v_ver_m_s"])
    ap.add_argument("--a-ver", type=float, default=TABLE_5_4["a_ver_m_s2"])
    ap.add_argument("--delta", type=float, default=0.5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--ball-fraction", type=float, default=1.0)
    ap.add_argument("--free-altitude", action="store_true",
                    help="let curves overshoot their end altitudes (free 3-D space, no "
                         "ceiling or ground: the CETSP setting); default is the product's "
                         "z-monotone curves")
    ap.add_argument("--ea-budget", type=float, default=5.0, help="EA time budget per run (s)")
    ap.add_argument("--sizes", type=int, nargs="*", default=[10, 30, 100, 300, 1000])
    ap.add_argument("--no-scaling", action="store_true")
    ap.add_argument("--make-instances", action="store_true")
    ap.add_argument("--scaling-child", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.make_instances:
        make_instances()
    elif args.scaling_child:
        scaling_child(args.scaling_child)
    elif args.instance:
        run_instance(args)
    else:
        builtin(args)


if __name__ == "__main__":
    main()
