"""Benchmark: planning time and memory against area and boundary vertices (issue 16, item 1).

    python bench/scale.py [--quick] [--timeout S] [--cases NAME,...] [--profile NAME]

Every case is planned the way a user would: a GeoJSON written to a temporary directory and
``plan-survey FILE --out DIR --quiet`` run in its own subprocess (``python -m
plan_survey.cli``), so the wall time includes start-up, loading and writing, and the peak
RSS is that process's alone (``resource.getrusage(RUSAGE_CHILDREN)`` read after each child,
the per-child maximum; a child that is killed for the time limit is reported as such).

Cases (defaults everywhere: 60° cone, 20–120 m, δ 2 m):
* squares of 1, 3 and 10 km side (``sq1``, ``sq3``, ``sq10``);
* a decagon of radius 600 m (``v10``) and the same decagon with 1,000 and 10,000 boundary
  vertices (``v1k``, ``v10k``): points along its edges pushed inwards by up to 6 m (a
  deterministic wiggle, several wavelengths per edge), so that the 10-vertex decagon is the
  convex hull of each and the areas agree within 0.3 %.

Printed per case: wall time, CPU time (user + system of the plan-survey process: on a
machine shared with other work the wall time is inflated, the CPU time much less), peak RSS, vantage count n, Kershner's bound 0.3849·A/R² at the
plan's altitude and n ÷ bound, the coverage fraction report.json gives, the mission time (s, all UAVs); then the growth
exponents, of wall and of CPU time: least-squares slope of log(time) on log(area) over the
squares, and of log(time) on log(V) over the boundaries, and the ratio time(v10k) / time(v10).

``--quick``: sq1, sq3, v10, v1k only (a few minutes). ``--baseline DIR`` plans the cases
(or ``--baseline-cases``) again with another tree's code, in the same run, and prints the
CPU-time ratios. ``--profile NAME`` runs one case in
this process under cProfile and prints the 30 most expensive functions by cumulative time.

The 30 km row through Dask is ``bench/scale_tiled.py`` (issue 16, item 2; another session's):
when that file exists, ``--tiled`` runs it and appends its printed rows here.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

KERSHNER = 2.0 / (3.0 * math.sqrt(3.0))  # 0.3849: thinnest covering of the plane by disks
LON0, LAT0 = 150.31, -33.71               # Katoomba, as the examples


def _frame():
    from plan_survey.terrain.frame import LocalFrame
    return LocalFrame.for_lonlat_bounds(LON0, LAT0, LON0, LAT0)


def square_m(side_m: float) -> np.ndarray:
    return np.array([(0, 0), (side_m, 0), (side_m, side_m), (0, side_m)], float)


def decagon_m(radius_m: float = 600.0) -> np.ndarray:
    ang = np.arange(10) * 2.0 * math.pi / 10.0
    return radius_m * np.column_stack([np.cos(ang), np.sin(ang)]) + radius_m


def wiggly_m(vertices: int, radius_m: float = 600.0, depth_m: float = 6.0) -> np.ndarray:
    """``vertices`` points along the decagon's edges, each pushed inwards (along the edge's
    inward normal) by depth·(1 − cos(2π·k·t))/2 ≥ 0, k = 7 wavelengths per edge; the decagon
    is its convex hull."""
    dec = decagon_m(radius_m)
    per = vertices // 10
    out = []
    centre = np.array([radius_m, radius_m])
    for e in range(10):
        a, b = dec[e], dec[(e + 1) % 10]
        t = np.arange(per) / per
        p = a + np.outer(t, b - a)
        u = (b - a) / np.hypot(*(b - a))
        nrm = np.array([-u[1], u[0]])
        if np.dot(centre - a, nrm) < 0:
            nrm = -nrm
        push = depth_m * 0.5 * (1.0 - np.cos(2.0 * math.pi * 7.0 * t))
        out.append(p + push[:, None] * nrm)
    return np.vstack(out)


def write_geojson(path: Path, ring_m: np.ndarray, home_m=None) -> None:
    fr = _frame()
    x0, y0 = fr.to_local(LON0, LAT0)
    x0, y0 = round(float(x0), -3), round(float(y0), -3)
    ring = np.vstack([ring_m, ring_m[:1]])
    lon, lat = fr.to_wgs84(ring[:, 0] + x0, ring[:, 1] + y0)
    feats = [{"type": "Feature", "properties": {"role": "area"},
              "geometry": {"type": "Polygon",
                           "coordinates": [[[round(float(a), 9), round(float(b), 9)]
                                            for a, b in zip(lon, lat)]]}}]
    if home_m is not None:
        hl, hb = fr.to_wgs84(home_m[0] + x0, home_m[1] + y0)
        feats.append({"type": "Feature", "properties": {"role": "home"},
                      "geometry": {"type": "Point", "coordinates": [float(hl), float(hb)]}})
    path.write_text(json.dumps({"type": "FeatureCollection", "features": feats}))


def area_of(ring_m: np.ndarray) -> float:
    x, y = ring_m[:, 0], ring_m[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


CASES = {
    "sq1": ("square", 1000.0), "sq3": ("square", 3000.0), "sq10": ("square", 10000.0),
    "v10": ("boundary", 10), "v1k": ("boundary", 1000), "v10k": ("boundary", 10000),
}
QUICK = ["sq1", "sq3", "v10", "v1k"]


def ring_of(name: str) -> np.ndarray:
    kind, size = CASES[name]
    if kind == "square":
        return square_m(size)
    return decagon_m() if size == 10 else wiggly_m(int(size))


def _maxrss_children_bytes() -> int:
    kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return kb * 1024 if sys.platform != "darwin" else kb


def run_case(name: str, workdir: Path, timeout_s: float, extra: list[str],
             tree: Path = REPO) -> dict:
    ring = ring_of(name)
    src = workdir / f"{name}.geojson"
    write_geojson(src, ring)
    out = workdir / f"{name}-plan{'' if tree == REPO else '-baseline'}"
    cmd = [sys.executable, "-m", "plan_survey.cli", str(src), "--out", str(out), "--quiet",
           *extra]
    # a fresh interpreter per case whose only child is plan-survey: its RUSAGE_CHILDREN
    # maximum is that plan's peak RSS alone
    probe = ("import resource,subprocess,sys,time;t=time.perf_counter();"
             "r=subprocess.run(sys.argv[2:],timeout=float(sys.argv[1]),capture_output=True);"
             "dt=time.perf_counter()-t;"
             "u=resource.getrusage(resource.RUSAGE_CHILDREN);"
             "print(r.returncode,dt,u.ru_maxrss,u.ru_utime+u.ru_stime);"
             "sys.stderr.write(r.stderr.decode()[-2000:])")
    row = dict(case=name, vertices=len(ring), area_m2=area_of(ring))
    try:
        r = subprocess.run([sys.executable, "-c", probe, str(timeout_s), *cmd],
                           capture_output=True, text=True, cwd=tree,   # -m: cwd first
                           timeout=timeout_s + 60)
    except subprocess.TimeoutExpired:
        return {**row, "error": f"timeout {timeout_s:.0f} s"}
    if r.returncode != 0 or not r.stdout.strip():
        tail = (r.stderr.strip().splitlines() or ["?"])[-1]
        return {**row, "error": "timeout" if "TimeoutExpired" in r.stderr else tail[:80]}
    rc, wall, rss_kb, cpu = r.stdout.split()
    row.update(rc=int(rc), wall_s=float(wall), rss_mib=int(rss_kb) / 1024.0,
               cpu_s=float(cpu))
    if int(rc) != 0:
        return {**row, "error": (r.stderr.strip().splitlines() or ["?"])[-1][:80]}
    rep = json.loads((out / "report.json").read_text())
    row.update(_report_numbers(rep, row["area_m2"]))
    return row


def _report_numbers(rep: dict, area_m2: float) -> dict:
    n = rep.get("vantage_point_count")
    alt = (rep.get("altitude_m") or {}).get("min")
    fov = (rep.get("camera") or {}).get("fov_deg")
    out = dict(n=n, fraction=rep.get("coverage_fraction"), alt_m=alt,
               bound_exact=[u.get("mission_time_lower_bound_s") for u in rep.get("uavs", [])],
               mission_s=sum(float(u.get("mission_time_s") or 0.0) for u in rep.get("uavs", [])))
    if alt and fov:
        radius = alt * math.tan(math.radians(fov) / 2.0)   # R at the lowest vantage point
        bound = KERSHNER * area_m2 / (radius * radius)
        out.update(kershner=bound, ratio=n / bound if n else None)
    return out


def slope(xs, ys) -> float:
    lx, ly = np.log(np.asarray(xs, float)), np.log(np.asarray(ys, float))
    return float(np.polyfit(lx, ly, 1)[0]) if len(lx) >= 2 else float("nan")


def profile_case(name: str, extra: list[str]) -> None:
    import cProfile
    import pstats

    from plan_survey.cli import main

    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / f"{name}.geojson"
        write_geojson(src, ring_of(name))
        prof = cProfile.Profile()
        t = time.perf_counter()
        prof.enable()
        try:
            main([str(src), "--out", str(Path(tmp) / "plan"), "--quiet", *extra])
        except SystemExit:
            pass
        prof.disable()
        print(f"{name}: {time.perf_counter() - t:.1f} s under cProfile")
        pstats.Stats(prof).sort_stats("cumulative").print_stats(30)
        pstats.Stats(prof).sort_stats("tottime").print_stats(20)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="sq1, sq3, v10, v1k only")
    ap.add_argument("--cases", help="comma-separated case names (" + ", ".join(CASES) + ")")
    ap.add_argument("--timeout", type=float, default=900.0, help="per case, s (900)")
    ap.add_argument("--profile", metavar="NAME", help="profile one case in-process")
    ap.add_argument("--tiled", action="store_true",
                    help="also run bench/scale_tiled.py (the 30 km Dask row) if present")
    ap.add_argument("--baseline", metavar="DIR", type=Path,
                    help="also plan each case with the plan_survey tree in DIR (e.g. "
                         "`git worktree add` or `git archive` of an older commit) in the "
                         "same run, and print the CPU-time ratio")
    ap.add_argument("--baseline-cases", help="cases for the baseline (default: all run)")
    ap.add_argument("extra", nargs="*", help="extra plan-survey flags (after --)")
    args = ap.parse_args(argv)
    if args.profile:
        profile_case(args.profile, args.extra)
        return 0
    names = args.cases.split(",") if args.cases else (QUICK if args.quick else list(CASES))
    print(f"# bench/scale.py {' '.join(sys.argv[1:])}")
    print(f"# {platform.node()} {platform.machine()} {os.cpu_count()} CPUs, Python "
          f"{platform.python_version()}, load average at start "
          f"{' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    rows = []
    hdr = (f"{'case':6} {'V':>6} {'area km2':>9} {'wall s':>8} {'CPU s':>7} {'RSS MiB':>8} {'n':>6} "
           f"{'alt m':>6} {'n/Kershner':>10} {'coverage':>8} {'mission s':>10}")
    print(hdr)
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            row = run_case(name, Path(tmp), args.timeout, args.extra)
            rows.append(row)
            if "error" in row:
                print(f"{name:6} {row['vertices']:>6} {row['area_m2'] / 1e6:>9.3f}  "
                      f"FAILED: {row['error']}", flush=True)
                continue
            ratio = row.get("ratio")
            print(f"{name:6} {row['vertices']:>6} {row['area_m2'] / 1e6:>9.3f} "
                  f"{row['wall_s']:>8.1f} {row['cpu_s']:>7.1f} {row['rss_mib']:>8.0f} {row['n']:>6} "
                  f"{row['alt_m'] if row['alt_m'] is not None else float('nan'):>6.0f} "
                  f"{ratio if ratio else float('nan'):>10.3f} "
                  f"{row['fraction'] if row['fraction'] is not None else float('nan'):>8.4f} "
                  f"{row['mission_s']:>10.1f}", flush=True)
        if args.baseline:
            base_names = (args.baseline_cases.split(",") if args.baseline_cases
                          else names)
            print(f"# baseline: {args.baseline}")
            for name in base_names:
                b = run_case(name, Path(tmp), args.timeout, args.extra, tree=args.baseline)
                mine = next((r for r in rows if r["case"] == name and "error" not in r), None)
                if "error" in b:
                    print(f"{name:6} baseline FAILED: {b['error']}", flush=True)
                    continue
                ratio = f"{mine['cpu_s'] / b['cpu_s']:.2f}" if mine else "—"
                print(f"{name:6} baseline wall {b['wall_s']:.1f} s, CPU {b['cpu_s']:.1f} s, "
                      f"RSS {b['rss_mib']:.0f} MiB, n {b['n']}, coverage {b['fraction']}, "
                      f"mission {b['mission_s']:.1f} s; CPU this tree / baseline {ratio}"
                      + (f", mission this tree / baseline {mine['mission_s'] / b['mission_s']:.4f}"
                         if mine and b['mission_s'] else ""), flush=True)
    ok = {r["case"]: r for r in rows if "error" not in r}
    sq = [ok[c] for c in ("sq1", "sq3", "sq10") if c in ok]
    bd = [ok[c] for c in ("v10", "v1k", "v10k") if c in ok]
    for key, what in (("wall_s", "wall time"), ("cpu_s", "CPU time")):
        if len(sq) >= 2:
            print(f"growth exponent of {what} in area ({', '.join(r['case'] for r in sq)}): "
                  f"{slope([r['area_m2'] for r in sq], [r[key] for r in sq]):.2f}")
        if len(bd) >= 2:
            print(f"growth exponent of {what} in V ({', '.join(r['case'] for r in bd)}): "
                  f"{slope([r['vertices'] for r in bd], [r[key] for r in bd]):.2f}")
        if "v10" in ok and "v10k" in ok:
            print(f"{what} v10k / v10: {ok['v10k'][key] / ok['v10'][key]:.2f}")
    tiled = REPO / "bench" / "scale_tiled.py"
    if args.tiled:
        if tiled.exists():   # the 30 km Dask row (issue 16, item 2): its own script and output
            subprocess.run([sys.executable, str(tiled)], cwd=REPO)
        else:
            print("30 km (Dask): bench/scale_tiled.py not present in this tree")
    return 0


if __name__ == "__main__":
    sys.exit(main())
