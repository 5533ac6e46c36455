"""Occlusion benchmark (issue 5): vantage counts and certificate speed.

One command: ``python bench/occlusion.py`` (``--quick`` for a smaller DEM).

1. **Vantage count** on obstacle scenes (the thesis 20 m × 20 m scene, the urban block, small
   random layouts): our Algorithm 3 + certify/repair/prune (``colouring_vantage_set``)
   against, on *one shared candidate pool* (lattices at 4 altitudes, the Algorithm 3
   points, points above every 7th cell at their lowest safe altitude, and our own
   solution's points, so that the ILP optimum is a lower bound for ours): a plain greedy
   set cover, greedy + prune, and the ILP optimum (scipy ``milp``).
2. **Certificate time** on a 1000 × 1000 DEM (matplotlib's Jacksboro DEM upsampled to
   10 m posts) with ≥ 300 vantage points at 120 m AGL (90° cone), peak memory; and GDAL's
   ``GDALViewshedGenerate`` (rasterio's bundled libgdal, MEM driver, max distance = cone
   radius) doing the same 300 visibility computations, as a ratio.
"""
from __future__ import annotations

import argparse
import math
import os
import platform
import resource
import sys
import tempfile
import time
import tracemalloc

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))
sys.path.insert(0, os.path.join(HERE, ".."))

from shapely.geometry import Polygon, box  # noqa: E402

from plan_survey.io.geojson_in import load_terrain  # noqa: E402
from plan_survey.mission.coverage.los import altitude_levels, candidate_lattice, certify_los  # noqa
from plan_survey.mission.types import VantageSet  # noqa: E402
from plan_survey.mission.vantage.colouring import (algorithm3_points,  # noqa: E402
                                                   colouring_vantage_set)
from plan_survey.models import Camera, Limits  # noqa: E402
from plan_survey.terrain.checks import allowed_positions, min_safe_alt_agl_m  # noqa: E402
from plan_survey.terrain.dem import Dem  # noqa: E402
from plan_survey.terrain.visibility import (build_occluders, cell_grid,  # noqa: E402
                                            cells_seen_from, surveyed_region,
                                            vantage_amsl_m)

EXAMPLES = os.path.join(HERE, "..", "examples")


def candidate_pool(t, cam, lim, res, seed=0, extra=()):
    """(list of (x, y, alt), list of cell arrays, n_cells) over one shared pool; ``extra``
    (x, y, alt) triples are added (our own solution, so the ILP bounds it)."""
    import shapely

    rng = np.random.default_rng(seed)
    occ = build_occluders(t)
    grid = cell_grid(t, res, occ=occ)
    allowed = allowed_positions(t).buffer(1e-7)
    pos = []
    region = surveyed_region(t)
    for alt in altitude_levels(lim, 4):
        for x, y in candidate_lattice(region, max(math.sqrt(3) * cam.footprint_radius_m(alt), res), rng):
            pos.append((float(x), float(y), float(alt)))
    xy, alt, _ = algorithm3_points(t, cam, lim)
    pos += [(float(a), float(b), float(c)) for (a, b), c in zip(xy, alt)]
    for c in range(0, len(grid), 7):
        pos.append((float(grid.x_m[c]), float(grid.y_m[c]), 0.0))
    pos += [tuple(map(float, e)) for e in extra]
    cands, cells = [], []
    for x, y, a in pos:
        if not shapely.contains_xy(allowed, x, y):
            continue
        a = max(a, min_safe_alt_agl_m(x, y, t, occ, lim))
        if a > lim.max_alt_m:
            continue
        p = vantage_amsl_m(np.array([[x, y]]), np.array([a]), occ)[0]
        cands.append((x, y, a))
        cells.append(cells_seen_from(p, grid, occ, cam.half_angle_tan))
    return cands, cells, len(grid)


def greedy(cells, n):
    unc = np.ones(n, bool)
    chosen = []
    while unc.any():
        gains = [np.count_nonzero(unc[c]) for c in cells]
        best = int(np.argmax(gains))
        if gains[best] == 0:
            return None
        chosen.append(best)
        unc[cells[best]] = False
    return chosen


def prune(chosen, cells, n):
    count = np.zeros(n, int)
    for i in chosen:
        count[cells[i]] += 1
    keep = []
    for i in sorted(chosen, key=lambda i: len(cells[i])):
        if np.all(count[cells[i]] >= 2):
            count[cells[i]] -= 1
        else:
            keep.append(i)
    return keep


def ilp(cells, n, time_limit_s=60.0):
    from scipy.optimize import Bounds, LinearConstraint, milp
    from scipy.sparse import csr_matrix

    rows = np.concatenate(cells)
    cols = np.concatenate([np.full(len(c), j) for j, c in enumerate(cells)])
    a = csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, len(cells)))
    if np.any(np.asarray(a.sum(axis=1)).ravel() == 0):
        return None, "infeasible"
    res = milp(np.ones(len(cells)), constraints=LinearConstraint(a, lb=1, ub=np.inf),
               integrality=np.ones(len(cells)), bounds=Bounds(0, 1),
               options={"time_limit": time_limit_s})
    if res.x is None:
        return None, res.message
    status = "optimal" if res.status == 0 else "time limit (best found)"
    return int(round(res.x.sum())), status


def scenes():
    from occlusion_cases import terrain

    thesis = load_terrain(os.path.join(EXAMPLES, "thesis-occlusion-20x20.geojson"))
    lim_t = Limits(min_alt_m=4, max_alt_m=25, delta_m=0.25, separation_m=1, clearance_m=0.5)
    yield "thesis 20x20 (res 0.25 m)", thesis, Camera(fov_deg=90), lim_t, 0.25, True
    rng = np.random.default_rng(5)
    for k in range(3):
        obs = []
        for _ in range(4):
            cx, cy = rng.uniform(6, 34, 2)
            r = rng.uniform(1.5, 4)
            n = int(rng.integers(3, 6))
            th = rng.uniform(0, 2 * math.pi)
            pts = [(cx + r * math.cos(th + 2 * math.pi * j / n),
                    cy + r * math.sin(th + 2 * math.pi * j / n)) for j in range(n)]
            if all(not Polygon(pts).buffer(1.5).intersects(Polygon(o[0])) for o in obs):
                obs.append((pts, None, float(rng.uniform(2, 9))))
        t = terrain(box(0, 0, 40, 40), obs)
        lim = Limits(min_alt_m=4, max_alt_m=15, delta_m=0.25, separation_m=1, clearance_m=0.5)
        yield f"random 40x40 #{k} ({len(obs)} obstacles, res 0.5 m)", t, Camera(fov_deg=70), \
            lim, 0.5, True
    urban = load_terrain(os.path.join(EXAMPLES, "urban-block.geojson"))
    yield "urban block 240x180 (res 2 m)", urban, Camera(fov_deg=60), Limits(), 2.0, True


def bench_counts(out):
    out.append("| scene | ours (Alg. 3 + repair + prune) | plain greedy | greedy + prune | "
               "ILP on the pool | pool size | time ours s |")
    out.append("|---|---|---|---|---|---|---|")
    for name, t, cam, lim, res, do_ilp in scenes():
        t0 = time.perf_counter()
        vs = colouring_vantage_set(t, cam, lim, resolution_m=res)
        t_ours = time.perf_counter() - t0
        assert vs.notes["certificate"].fraction_seen == 1.0
        cands, cells, n = candidate_pool(
            t, cam, lim, res, extra=[(x, y, a) for (x, y), a in zip(vs.xy_m, vs.alt_m)])
        g = greedy(cells, n)
        gp = prune(g, cells, n) if g is not None else None
        opt, status = ilp(cells, n) if do_ilp else (None, "skipped")
        out.append(f"| {name} | {len(vs)} | {len(g) if g else '—'} | "
                   f"{len(gp) if gp else '—'} | {opt if opt is not None else '—'} ({status}) "
                   f"| {len(cands)} | {t_ours:.2f} |")
        print(out[-1], flush=True)


def bench_certificate(out, size=1000, n_points=300):
    from scipy.ndimage import zoom
    from matplotlib import cbook
    import rasterio
    from rasterio.transform import from_origin

    import gdal_oracle
    from occlusion_cases import terrain

    z0 = np.asarray(cbook.get_sample_data("jacksboro_fault_dem.npz")["elevation"], float)
    z = zoom(z0, (size / z0.shape[0], size / z0.shape[1]), order=1)[:size, :size]
    res = 10.0
    dem = Dem(z_m=z[::-1].copy(), x0_m=0.0, y0_m=0.0, res_m=res, source="jacksboro x10")
    ext = (size - 1) * res
    t = terrain(box(0, 0, ext, ext), dem=dem)
    cam = Camera(fov_deg=90)
    side = int(math.ceil(math.sqrt(n_points)))
    g = (np.arange(side) + 0.5) * ext / side
    xy = np.array([(x, y) for x in g for y in g])[:max(n_points, side * side)]
    alt = np.full(len(xy), 120.0)
    vs = VantageSet(xy_m=xy, alt_m=alt, footprint_radius_m=alt * cam.half_angle_tan,
                    method="bench")
    t0 = time.perf_counter()
    cert = certify_los(vs, t, cam)
    t_ours = time.perf_counter() - t0
    # memory in a second run: tracemalloc slows numpy's allocations down, so not timed
    tracemalloc.start()
    certify_los(vs, t, cam)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    out.append(f"- certificate: {size}×{size} DEM (10 m posts, {np.ptp(z):.0f} m relief), "
               f"{len(vs)} vantage points at 120 m AGL, 90° cone: **{t_ours:.2f} s**, "
               f"fraction seen {cert.fraction_seen:.4f}, resolution {cert.resolution_m} m, "
               f"traced peak memory {peak / 2**20:.0f} MiB, process max RSS "
               f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
    print(out[-1], flush=True)
    impl = gdal_oracle.available()
    if impl != "ctypes":
        out.append(f"- GDAL comparison skipped (ctypes libgdal not available: {impl})")
        return
    lib = gdal_oracle._lib()
    with tempfile.TemporaryDirectory() as d:
        tif = os.path.join(d, "dem.tif")
        north = dem.y0_m + (size - 1) * res + res / 2
        with rasterio.open(tif, "w", driver="GTiff", width=size, height=size, count=1,
                           dtype="float64", crs="EPSG:32616",
                           transform=from_origin(-res / 2, north, res, res)) as dst:
            dst.write(dem.z_m[::-1], 1)
        ds = lib.GDALOpen(tif.encode(), 0)
        band = lib.GDALGetRasterBand(ds, 1)
        occ = build_occluders(t)
        pts = vantage_amsl_m(xy, alt, occ)
        zmin = float(dem.z_m.min())
        t0 = time.perf_counter()
        for p in pts:
            md = (p[2] - zmin) * cam.half_angle_tan
            h = lib.GDALViewshedGenerate(band, b"MEM", b"", None, float(p[0]), float(p[1]),
                                         120.0, 0.0, 255.0, 0.0, 0.0, -1.0, 0.0, 2, md,
                                         None, None, 1, None)
            lib.GDALClose(h)
        t_gdal = time.perf_counter() - t0
        lib.GDALClose(ds)
    out.append(f"- GDAL GDALViewshedGenerate, same {len(vs)} observers, max distance = cone "
               f"radius over the lowest ground: {t_gdal:.2f} s → ours/GDAL time ratio "
               f"**{t_ours / t_gdal:.2f}** (GDAL computes visibility only; ours also "
               f"windows the cells, tests the cone and unions the seen sets)")
    print(out[-1], flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="400×400 DEM, skip the urban ILP")
    args = ap.parse_args()
    out = [f"Machine: {platform.processor() or platform.machine()}, "
           f"{os.cpu_count()} CPUs, Python {platform.python_version()}", ""]
    bench_counts(out)
    out.append("")
    bench_certificate(out, size=400 if args.quick else 1000)
    print()
    print("\n".join(out))


if __name__ == "__main__":
    main()
