"""Check that rect_lattice_vantage_set gives identical results to a reference revision.

    python bench/check_rect_identical.py [--ref REV] [--cache FILE] [--only NAME ...]

The reference is the module's source at git revision REV (default: the commit before the
fast strip/lattice search), loaded as a sibling module of the package so its relative
imports resolve. For each case both are run in this process; points, yaw, altitudes,
footprint radii, status and notes (all but time_s) must be equal (arrays bit for bit).
CPU time (process time) of each is printed. --cache stores the reference's outputs (pickle)
so a second run only times the new code.
"""
from __future__ import annotations

import argparse
import importlib.util
import math
import pickle
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from shapely.geometry import Polygon, box

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from plan_survey.io.geojson_in import load_terrain  # noqa: E402
from plan_survey.mission.vantage import rect_lattice as new  # noqa: E402
from plan_survey.models import Camera, Limits, catalogue_camera  # noqa: E402
from plan_survey.terrain.frame import LocalFrame  # noqa: E402
from plan_survey.terrain.model import Terrain  # noqa: E402

REF_REV = "8bbe470"
MOD = "plan_survey/mission/vantage/rect_lattice.py"


def load_reference(rev: str):
    src = subprocess.run(["git", "show", f"{rev}:{MOD}"], cwd=REPO, capture_output=True,
                         text=True, check=True).stdout
    name = "plan_survey.mission.vantage._rect_lattice_reference"
    spec = importlib.util.spec_from_loader(name, loader=None)
    mod = importlib.util.module_from_spec(spec)
    mod.__package__ = "plan_survey.mission.vantage"
    exec(compile(src, f"{rev}:{MOD}", "exec"), mod.__dict__)
    return mod


def local_terrain(*polys) -> Terrain:
    frame = LocalFrame.for_lonlat_bounds(150.31, -33.71, 150.31, -33.71)
    c = polys[0].centroid
    return Terrain(source="check", areas=list(polys), frame=frame, home_xy_m=(c.x, c.y))


def cases():
    p4 = catalogue_camera("phantom-4-rtk")
    cam = Camera(sensor_width_mm=13.2, sensor_height_mm=8.8, focal_length_mm=8.8,
                 image_width_px=5472, image_height_px=3648)
    kat = load_terrain(str(REPO / "examples/katoomba-700x900.geojson"))
    small = local_terrain(box(251000, 6267000, 251160, 6267110))
    gsd_alt = p4.height_for_gsd_m(1.5)
    ov = p4.model_copy(update={"overlap_front_pct": 80.0, "overlap_side_pct": 70.0})
    ov2 = cam.model_copy(update={"overlap_front_pct": 75.0, "overlap_side_pct": 60.0})
    concave = local_terrain(Polygon([(251000, 6267000), (251300, 6267000), (251300, 6267080),
                                     (251120, 6267090), (251110, 6267250), (251000, 6267250)]))
    ang = np.linspace(0, 2 * math.pi, 11)[:-1]
    star = local_terrain(Polygon([(251000 + (200 if k % 2 else 90) * math.cos(a),
                                   6267000 + (200 if k % 2 else 90) * math.sin(a))
                                  for k, a in enumerate(ang)]))
    holed = local_terrain(box(251000, 6267000, 251400, 6267300).difference(
        box(251120, 6267100, 251260, 6267180)).difference(
        Polygon([(251300, 6267200), (251350, 6267220), (251320, 6267260)])))
    skew = local_terrain(Polygon([(251000, 6267000), (251300, 6267040), (251260, 6267230),
                                  (251040, 6267180)]))
    # a spike 1e-9 m wide along y = +200 (kept by GEOS as a sliver) and a notch touching
    # the strips' grid lines exactly
    spiked = local_terrain(Polygon([(251000, 6267000), (251228, 6267190), (251238, 6267200),
                                    (251230, 6267200), (251265, 6267200.000000001),
                                    (251300, 6267000)]))
    notched = local_terrain(box(251000, 6267000, 251240, 6267180).difference(
        box(251100, 6267000, 251140, 6267060)))
    nofly = Terrain(source="check", areas=[box(251000, 6267000, 251300, 6267200)],
                    frame=LocalFrame.for_lonlat_bounds(150.31, -33.71, 150.31, -33.71),
                    home_xy_m=(251150.0, 6267100.0),
                    no_fly=[box(251140, 6267094, 251150, 6267106),
                            Polygon([(251270, 6267170), (251285, 6267172), (251276, 6267184)])])
    holed_ex = load_terrain(str(REPO / "examples/holed-area.geojson"))
    two_ex = load_terrain(str(REPO / "examples/two-areas-600x600.geojson"))
    two = local_terrain(box(251000, 6267000, 251200, 6267150),
                        Polygon([(251300, 6267050), (251500, 6267000), (251450, 6267200)]))
    return [
        ("katoomba-60", kat, p4, Limits(altitude_m=60.0), None),
        ("katoomba-100", kat, p4, Limits(altitude_m=100.0), None),
        ("katoomba-60-overlap-80-70", kat, ov, Limits(altitude_m=60.0), None),
        ("small-gsd1.5", small, p4, Limits(altitude_m=gsd_alt), None),
        ("small-gsd1.5-yaw0", small, p4, Limits(altitude_m=gsd_alt), 0.0),
        ("small-gsd1.5-yaw30", small, p4, Limits(altitude_m=gsd_alt), 30.0),
        ("small-gsd1.5-yaw137.5", small, p4, Limits(altitude_m=gsd_alt), 137.5),
        ("small-30m-overlap-75-60", small, ov2, Limits(altitude_m=30.0), None),
        ("concave-L-40m", concave, cam, Limits(altitude_m=40.0), None),
        ("star-35m-yaw12", star, cam, Limits(altitude_m=35.0), 12.0),
        ("star-50m", star, cam, Limits(altitude_m=50.0), None),
        ("holed-35m", holed, cam, Limits(altitude_m=35.0), None),
        ("holed-35m-overlap", holed, ov2, Limits(altitude_m=35.0), None),
        ("skew-40m-yaw23", skew, cam, Limits(altitude_m=40.0), 23.0),
        ("two-parts-30m", two, cam, Limits(altitude_m=30.0), None),
        ("no-fly-30m", nofly, cam, Limits(altitude_m=30.0), None),
        ("no-fly-30m-yaw45", nofly, cam, Limits(altitude_m=30.0), 45.0),
        ("example-holed-60m", holed_ex, p4, Limits(altitude_m=60.0), None),
        ("example-two-areas-80m", two_ex, p4, Limits(altitude_m=80.0), None),
        ("spiked-30m", spiked, cam, Limits(altitude_m=30.0), None),
        ("notched-30m-yaw0", notched, cam, Limits(altitude_m=30.0), 0.0),
        ("notched-30m", notched, cam, Limits(altitude_m=30.0), None),
    ]


def summary(vs) -> dict:
    notes = {k: v for k, v in vs.notes.items() if k != "time_s"}
    return dict(xy_m=vs.xy_m, alt_m=vs.alt_m, r=vs.footprint_radius_m, yaw_deg=vs.yaw_deg,
                status=vs.status, method=vs.method, notes=notes)


def same(a: dict, b: dict) -> list[str]:
    bad = []
    for k in ("xy_m", "alt_m", "r", "yaw_deg"):
        if a[k].shape != b[k].shape or not np.array_equal(a[k], b[k]):
            bad.append(k)
    for k in ("status", "method", "notes"):
        if a[k] != b[k]:
            bad.append(k)
    return bad


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ref", default=REF_REV)
    ap.add_argument("--cache", default=None)
    ap.add_argument("--only", nargs="*", default=None)
    a = ap.parse_args(argv)
    cache = {}
    if a.cache and Path(a.cache).exists():
        cache = pickle.loads(Path(a.cache).read_bytes())
    ref = None
    failed = 0
    tot_old = tot_new = 0.0
    for name, terrain, camera, limits, yaw in cases():
        if a.only and name not in a.only:
            continue
        key = (a.ref, name)
        if key in cache:
            old, t_old = cache[key]
        else:
            ref = ref or load_reference(a.ref)
            t0 = time.process_time()
            old = summary(ref.rect_lattice_vantage_set(terrain, camera, limits, yaw_deg=yaw))
            t_old = time.process_time() - t0
            cache[key] = (old, t_old)
        t0 = time.process_time()
        got = summary(new.rect_lattice_vantage_set(terrain, camera, limits, yaw_deg=yaw))
        t_new = time.process_time() - t0
        bad = same(old, got)
        failed += bool(bad)
        tot_old += t_old
        tot_new += t_new
        print(f"{name:28s} n={len(got['xy_m']):4d} yaw={got['notes']['yaw_deg']:7.2f} "
              f"ref {t_old:6.2f} s CPU, new {t_new:6.2f} s CPU  "
              f"{'IDENTICAL' if not bad else 'DIFFERENT: ' + ', '.join(bad)}", flush=True)
        if a.cache:
            Path(a.cache).write_bytes(pickle.dumps(cache))
    print(f"total: ref {tot_old:.2f} s CPU, new {tot_new:.2f} s CPU; "
          f"{'all identical' if not failed else f'{failed} case(s) differ'}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
