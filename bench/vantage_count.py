"""Benchmark: certified vantage-point counts against the bound and three baselines.

    python bench/vantage_count.py [--quick] [--milp-seconds 60]

Cases: (a) the 700 m × 900 m Katoomba example (examples/katoomba-700x900.geojson) at
z = 109 m, α = 90° (R = 109 m), plus the full 700 × 900 rectangle for reference;
(b) a 5 km × 5 km square at R = 100 m; (c) ten seeded random polygons (some with holes).

For each case, all measured in this run:
* ours      — plan_survey.mission.vantage.lattice.lattice_vantage_set, certified by
              certify_flat (repaired by repair_and_prune if it were short of 1.0);
* Kershner  — the area bound 0.3849·A/R² (thinnest covering of the plane);
* lattice   — §5.2.2.1 exactly as written: vertices of Δ(λ, x0, y0) whose hexagonal cell
              meets the area, best of 200 random (λ, x0, y0);
* Voronoi   — the Voronoi-cell method the thesis compares with ([40]): n sites, Lloyd
              iterations (each site to the centroid of its clipped Voronoi cell, kept over the
              area), success when every cell lies within R of its site; smallest such n
              (galloping then bisection over n);
* MILP      — scipy.optimize.milp set cover over a candidate grid (spacing R/8 inside the
              area) of sample points (grid R/4 + boundary), with lazy sample generation: the
              solution is certified by certify_flat and the uncovered pieces' points are added
              as samples until it certifies; reported when that finishes within the time limit.
Planning time and peak memory (tracemalloc peak of Python allocations and the process's
max RSS) are reported for (a) and (b).
"""
from __future__ import annotations

import argparse
import math
import platform
import resource
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import shapely
from scipy.optimize import Bounds, LinearConstraint, milp
from scipy.sparse import csr_matrix
from scipy.spatial import cKDTree
from shapely.geometry import Polygon, box

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from plan_survey.mission.coverage.flat import certify_flat, planning_radius_m, repair_and_prune  # noqa: E402
from plan_survey.mission.vantage.disk_cover import cell_radii_m, clipped_cells, project_inside  # noqa: E402
from plan_survey.mission.types import VantageSet  # noqa: E402
from plan_survey.mission.vantage.lattice import lattice_only_search, lattice_vantage_set  # noqa: E402
from plan_survey.models import Camera, Limits  # noqa: E402
from plan_survey.terrain.frame import LocalFrame  # noqa: E402
from plan_survey.terrain.model import Terrain  # noqa: E402

KERSHNER = 2.0 / (3.0 * math.sqrt(3.0))  # 0.3849
CAM = Camera(fov_deg=90.0)  # R = altitude
FRAME = LocalFrame.for_lonlat_bounds(150.3, -33.72, 150.32, -33.70)


def terrain_of(geom) -> Terrain:
    areas = [g for g in shapely.get_parts(geom) if isinstance(g, Polygon)]
    c = geom.representative_point()
    return Terrain(source="bench", frame=FRAME, areas=areas, home_xy_m=(c.x, c.y))


def vset(xy, R) -> VantageSet:
    xy = np.asarray(xy, float).reshape(-1, 2)
    return VantageSet(xy_m=xy, alt_m=np.full(len(xy), R), footprint_radius_m=np.full(len(xy), R),
                      method="baseline")


# ------------------------------------------------------------------------ ours -----------
def ours(terrain: Terrain, R: float, seed: int = 0, trace: bool = False):
    """Plan + certify (+ repair if needed). Returns (vantage, certificate, seconds, traced
    peak bytes). Timing runs untraced: tracemalloc slows Python allocations ~1.7×, so the
    memory peak comes from a separate traced run when ``trace`` is set."""
    limits = Limits(altitude_m=R)  # fov 90°: alt = R

    def run():
        v = lattice_vantage_set(terrain, CAM, limits, seed=seed)
        cert = certify_flat(v, terrain, CAM)
        if not cert.certified:
            v = repair_and_prune(v, terrain, CAM, limits)
            cert = certify_flat(v, terrain, CAM)
        return v, cert

    t0 = time.perf_counter()
    v, cert = run()
    dt = time.perf_counter() - t0
    peak = 0
    if trace:
        tracemalloc.start()
        run()
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    return v, cert, dt, peak


# ------------------------------------------------------------------- Voronoi / Lloyd -----
def lloyd_covers(region, allowed, inner, R, n, rng, iterations=80) -> bool:
    """Savkin–Huang style: n sites, Lloyd (centroid) iterations, success when every clipped
    cell lies within R (planning radius) of its site."""
    r = planning_radius_m(R)
    x0, y0, x1, y1 = region.bounds
    pts = np.empty((0, 2))
    while len(pts) < n:  # uniform random sites over the area
        c = rng.uniform((x0, y0), (x1, y1), size=(2 * n, 2))
        pts = np.vstack([pts, c[shapely.contains_xy(region, c[:, 0], c[:, 1])]])
    p = pts[:n]
    for _ in range(iterations):
        cells = clipped_cells(p, region, r)
        if cell_radii_m(p, cells).max() <= r * (1 + 1e-7):
            return True
        ne = ~shapely.is_empty(cells)
        c = p.copy()
        c[ne] = shapely.get_coordinates(shapely.centroid(cells[ne]))
        p = project_inside(c, allowed, inner)
    return cell_radii_m(p, clipped_cells(p, region, r)).max() <= r * (1 + 1e-7)


def voronoi_baseline(region, R, seed=0, tries=2, iterations=80) -> int:
    """Smallest n for which Lloyd succeeds (in any of ``tries`` seeded starts)."""
    allowed = region
    inner = region.buffer(-1e-3)
    rng_seed = [seed]

    def ok(n):
        for t in range(tries):
            if lloyd_covers(region, allowed, inner, R, n,
                            np.random.default_rng(rng_seed[0] * 1000 + n * 7 + t), iterations):
                return True
        return False

    lo = max(1, math.ceil(KERSHNER * region.area / R**2)) - 1  # known to fail (below bound)
    hi = lo + 1
    while not ok(hi):
        lo, hi = hi, max(hi + 1, math.ceil(hi * 1.06))
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if ok(mid):
            hi = mid
        else:
            lo = mid
    return hi


# ------------------------------------------------------------------------- MILP ----------
def milp_baseline(terrain: Terrain, R: float, seconds: float, cand_div: float = 5.0,
                  samp_div: float = 3.0):
    """Set cover over a candidate grid (spacing R/cand_div) with lazily added samples (start:
    grid R/samp_div and boundary points). Returns (count or None, rounds, status text); on
    the time limit only the incumbent's size and gap are reported (in the status text)."""
    region = terrain.region
    r = planning_radius_m(R)
    t_end = time.perf_counter() + seconds
    x0, y0, x1, y1 = region.bounds
    g = R / cand_div
    gx, gy = np.meshgrid(np.arange(x0, x1 + g, g), np.arange(y0, y1 + g, g))
    cand = np.column_stack([gx.ravel(), gy.ravel()])
    cand = cand[shapely.contains_xy(region, cand[:, 0], cand[:, 1])]
    s = R / samp_div
    sx, sy = np.meshgrid(np.arange(x0, x1 + s, s), np.arange(y0, y1 + s, s))
    samp = np.column_stack([sx.ravel(), sy.ravel()])
    samp = samp[shapely.contains_xy(region, samp[:, 0], samp[:, 1])]
    samp = np.vstack([samp, shapely.get_coordinates(shapely.segmentize(region.boundary, s))])
    tree = cKDTree(cand)
    rounds = 0
    while True:
        rounds += 1
        left = t_end - time.perf_counter()
        if left <= 0:
            return None, rounds, "time limit"
        rows, cols = [], []
        for i, nb in enumerate(tree.query_ball_point(samp, r)):
            rows.extend([i] * len(nb))
            cols.extend(nb)
        if any(len(nb) == 0 for nb in tree.query_ball_point(samp, r)):
            return None, rounds, "a sample has no candidate within R"
        A = csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(samp), len(cand)))
        res = milp(np.ones(len(cand)), constraints=LinearConstraint(A, lb=1, ub=np.inf),
                   integrality=np.ones(len(cand)), bounds=Bounds(0, 1),
                   options=dict(time_limit=left, disp=False))
        if res.status != 0 and res.x is None:
            return None, rounds, f"milp status {res.status}, no incumbent ({res.message})"
        chosen = cand[res.x > 0.5]
        cert = certify_flat(vset(chosen, R), terrain, CAM)
        if res.status != 0:
            gap = getattr(res, "mip_gap", float("nan"))
            state = "certified" if cert.certified else "not certified"
            return None, rounds, (f"time limit; incumbent {len(chosen)} ({state}), "
                                  f"MIP gap {gap:.0%} after {rounds} round(s)")
        if cert.certified:
            return len(chosen), rounds, "optimal over the grid, certified"
        extra = []
        for piece in shapely.get_parts(cert.uncovered):
            if piece.area <= 0:
                continue
            extra.append(np.array(piece.representative_point().coords[0]))
            extra.extend(shapely.get_coordinates(piece)[:8])
        if not extra:
            return None, rounds, "uncovered slivers without points"
        samp = np.vstack([samp, np.array(extra)])


# ------------------------------------------------------------------------ cases ----------
def random_polygon(rng) -> tuple[Polygon, float]:
    n = int(rng.integers(6, 13))
    scale = float(rng.uniform(200.0, 600.0))
    radii = scale * rng.uniform(0.45, 1.0, n)
    ang = rng.uniform(0, 2 * math.pi) + np.sort(rng.uniform(0, 2 * math.pi, n))
    outer = Polygon(np.column_stack([radii * np.cos(ang), radii * np.sin(ang)]))
    outer = shapely.make_valid(outer)
    if not isinstance(outer, Polygon):
        outer = max(shapely.get_parts(outer), key=lambda g: g.area if isinstance(g, Polygon) else 0)
    holes = []
    for _ in range(int(rng.integers(0, 3))):
        c = rng.uniform(-0.4 * scale, 0.4 * scale, 2)
        h = shapely.Point(c).buffer(float(rng.uniform(0.05, 0.15)) * scale, quad_segs=2)
        if outer.buffer(-5.0).contains(h) and all(h.distance(o) > 5 for o in holes):
            holes.append(h)
    poly = Polygon(outer.exterior.coords, [h.exterior.coords for h in holes])
    R = float(rng.choice([40.0, 60.0, 80.0, 100.0]))
    return poly, R


def katoomba():
    path = REPO / "examples" / "katoomba-700x900.geojson"
    if path.exists():
        from plan_survey.io.geojson_in import load_terrain
        t = load_terrain(path)
        return t, "katoomba-700x900.geojson"
    poly = Polygon([(0, 0), (700, 40), (680, 520), (560, 900), (300, 700), (60, 900), (20, 400)])
    return terrain_of(poly), "fallback irregular 700x900 polygon"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="skip case (b)'s baselines")
    ap.add_argument("--milp-seconds", type=float, default=60.0)
    ap.add_argument("--timing-only", action="store_true",
                    help="only time our planning of (a) and (b), 3 runs each (median)")
    args = ap.parse_args(argv)
    if args.timing_only:
        tk, kname = katoomba()
        for name, terrain, R in [("(a) " + kname, tk, 109.0),
                                 ("(b) 5 km x 5 km", terrain_of(box(0, 0, 5000, 5000)), 100.0)]:
            runs = [ours(terrain, R, trace=(k == 0)) for k in range(3)]
            t = sorted(r[2] for r in runs)[1]
            peak = max(r[3] for r in runs) / 2**20
            rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
            print(f"{name}: {len(runs[0][0])} points, certified {runs[0][1].fraction_seen}, "
                  f"plan+certify median {t:.3f} s, tracemalloc peak {peak:.1f} MiB, "
                  f"process max RSS so far {rss:.0f} MiB")
        return 0

    cases = []
    tk, kname = katoomba()
    cases.append(("(a) " + kname, tk, 109.0, True))
    cases.append(("(a') full 700x900 rectangle", terrain_of(box(0, 0, 700, 900)), 109.0, False))
    cases.append(("(b) 5 km x 5 km square", terrain_of(box(0, 0, 5000, 5000)), 100.0, True))
    rng = np.random.default_rng(2026)
    for k in range(10):
        poly, R = random_polygon(rng)
        cases.append((f"(c{k}) random, {len(poly.interiors)} holes", terrain_of(poly), R, False))

    print(f"# vantage_count  python {platform.python_version()}  {platform.machine()}  "
          f"{platform.processor() or ''}")
    header = ("| case | A m² | R m | ours | Kershner | ours/K | lattice-only | ours/lat | "
              "Voronoi | ours/Vor | MILP | ours/MILP | plan s | peak MiB |")
    print(header)
    print("|" + "---|" * (header.count("|") - 1))
    rows = []
    for name, terrain, R, timed in cases:
        region = terrain.region
        v, cert, dt, peak = ours(terrain, R, trace=timed)
        assert cert.fraction_seen == 1.0, (name, cert.uncovered_area_m2)
        n = len(v)
        kb = KERSHNER * region.area / R**2
        lat, _, _ = lattice_only_search(region, R, restarts=200, seed=1)
        big = region.area / R**2 > 1000
        vor = None if (big and args.quick) else voronoi_baseline(
            region, R, tries=1 if big else 2, iterations=60 if big else 80)
        if big:
            m, mstat = None, "not attempted (candidate grid ~160k)"
        else:
            m, _, mstat = milp_baseline(terrain, R, args.milp_seconds)
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        fmt = lambda x: "—" if x is None else f"{x}"  # noqa: E731
        ratio = lambda b: "—" if not b else f"{n / b:.3f}"  # noqa: E731
        row = (f"| {name} | {region.area:,.0f} | {R:g} | {n} | {kb:.1f} | {n / kb:.3f} | "
               f"{len(lat)} | {ratio(len(lat))} | {fmt(vor)} | {ratio(vor)} | {fmt(m)} | "
               f"{ratio(m)} | {dt:.2f} | "
               + (f"{peak / 2**20:.1f} (RSS {rss:.0f})" if timed else "") + " |")
        print(row, flush=True)
        if m is None and not big:
            print(f"    MILP: {mstat}", flush=True)
        rows.append((name, n, kb, len(lat), vor, m))
    ok_b = [r for r in rows if r[0].startswith("(b)")]
    if ok_b:
        print(f"(b) ours / Kershner = {ok_b[0][1] / ok_b[0][2]:.3f} (target ≤ 1.06)")
    for r in rows:
        if r[0].startswith("(a)") or r[0].startswith("(c"):
            print(f"{r[0]}: ours/lattice {r[1] / r[3]:.3f} (target ≤ 0.90), "
                  f"ours < Voronoi: {r[4] is None or r[1] < r[4]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
