"""Tiled planning over Dask at survey scale (issue 16 item 2; docs/tiling.md).

    .venv/bin/python bench/scale_tiled.py --km 10 --workers 2 [--tile-km K] [--full]
    .venv/bin/python bench/scale_tiled.py --km 3 --workers 1 2      # speed-up in one run

Plans a flat S km × S km square (local frame) at the default camera and altitude band, the
vantage points tiled over N workers of a ``LocalCluster`` (worker processes), and prints per
run: wall time, peak RSS (this process, and the largest worker process), the vantage count
÷ the Kershner bound A / ((3√3/2)·R²) with R the plan's certified footprint radius (the
δ-robust one: the radius every point is certified with), the same ÷ the bound at the
nominal footprint radius of the highest altitude, and the whole-area certificate (its
fraction and its method). Several worker counts in one command give the time ratios
against the first, measured in the same run. ``--full`` runs the whole pipeline (tours,
path certificate; ETSP tours: the SOM is the untiled stage's cost) instead of the vantage
stage and its certificate alone.
"""
from __future__ import annotations

import argparse
import math
import os
import resource
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from shapely.geometry import box  # noqa: E402

from plan_survey.models import Camera, Limits  # noqa: E402
from plan_survey.terrain.frame import LocalFrame  # noqa: E402
from plan_survey.terrain.model import Terrain  # noqa: E402

KERSHNER = 1.5 * math.sqrt(3.0)


def square_terrain(km: float) -> Terrain:
    frame = LocalFrame.for_lonlat_bounds(150.0, -34.2, 150.4, -33.8)
    side = km * 1000.0
    x0, y0 = 300_000.0, 6_230_000.0   # UTM-sized coordinates, as a loaded GeoJSON has
    return Terrain(source=f"square {km:g} km", frame=frame,
                   areas=[box(x0, y0, x0 + side, y0 + side)], home_xy_m=(x0, y0))


def _rss_mib() -> tuple[float, float]:
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    return own, kids


def run(km: float, workers: int, *, tile_km=None, full: bool = False, seed: int = 0,
        camera: Camera = Camera(), limits: Limits = Limits(), progress=None) -> dict:
    """Plan the square tiled over ``workers`` local workers; return the measured figures."""
    from plan_survey.pipeline import plan_survey, tiled_vantage_set

    terrain = square_terrain(km)
    tile_m = "auto" if tile_km is None else tile_km * 1000.0
    t0 = time.perf_counter()
    if full:
        plan = plan_survey(terrain, camera=camera, limits=limits, seed=seed, tile_m=tile_m,
                           workers=workers, planner="etsp", progress=progress)
        vantage, cert = plan.vantage, plan.certificate
    else:
        vantage, cert = tiled_vantage_set(terrain, camera, limits, seed=seed, tile_m=tile_m,
                                          workers=workers, progress=progress)
    wall = time.perf_counter() - t0
    own, kids = _rss_mib()
    r_cert = float(vantage.footprint_radius_m.max())
    alt = limits.altitude_m if limits.altitude_m is not None else limits.max_alt_m
    r_nom = camera.footprint_radius_m(alt)
    area = terrain.area_m2
    tiling = vantage.notes["tiling"]
    return {"km": km, "workers": workers, "tiles": len(tiling["tiles"]),
            "tile_m": tiling["tile_m"], "wall_s": wall, "rss_mib": own,
            "worker_rss_mib": kids, "points": len(vantage),
            "kershner": len(vantage) / (area / (KERSHNER * r_cert ** 2)),
            "kershner_nominal": len(vantage) / (area / (KERSHNER * r_nom ** 2)),
            "fraction": cert.fraction_seen, "certified": cert.certified,
            "method": cert.method, "seams": tiling["seams"], "full": full}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--km", type=float, default=10.0, help="side of the square, km (10)")
    p.add_argument("--workers", type=int, nargs="+", default=[os.cpu_count() or 1])
    p.add_argument("--tile-km", type=float, default=None)
    p.add_argument("--full", action="store_true", help="the whole pipeline (ETSP tours)")
    p.add_argument("--progress", action="store_true",
                   help="the pipeline's progress lines on stderr (where the time goes)")
    args = p.parse_args(argv)
    progress = None
    if args.progress:
        from plan_survey.progress import PlainReporter
        progress = PlainReporter(sys.stderr)
    print(f"# square {args.km:g} km, tiles {args.tile_km or 'auto'}, "
          f"{'whole pipeline' if args.full else 'vantage stage + whole-area certificate'}; "
          f"machine: {os.cpu_count()} cores (shared: times inflated by other load)")
    print(f"{'workers':>7} {'tiles':>5} {'wall s':>8} {'x first':>7} {'RSS MiB':>8} "
          f"{'worker MiB':>10} {'points':>7} {'/Kershner':>9} {'/K nominal':>10} "
          f"{'certificate':>22} seams")
    first = None
    for w in args.workers:
        r = run(args.km, w, tile_km=args.tile_km, full=args.full, progress=progress)
        first = first or r["wall_s"]
        cert = f"{r['fraction']:.6f} {r['method']}"
        print(f"{w:>7} {r['tiles']:>5} {r['wall_s']:>8.1f} {r['wall_s'] / first:>7.2f} "
              f"{r['rss_mib']:>8.0f} {r['worker_rss_mib']:>10.0f} {r['points']:>7} "
              f"{r['kershner']:>9.4f} {r['kershner_nominal']:>10.4f} {cert:>22} "
              f"{r['seams']}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
