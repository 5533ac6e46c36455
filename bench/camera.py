"""Photo counts of three ways to survey an area with a rectangular camera, at one GSD.

    python bench/camera.py [--gsd-cm 1.5] [--square-km S [S ...]] [--a-limit-s 1800]

For each area (the Katoomba example; with ``--square-km S`` also S km × S km squares) and
each camera (DJI Phantom 4 RTK, DJI Zenmuse P1 35 mm), all at the altitude that gives the
GSD at nadir (``Camera.height_for_gsd_m``), fixed, no δ margin (the same for all three):

(a) cone   the hexagonal lattice generator with the cone inscribed in the footprint (what
           plan-survey plans with ``--footprint cone``), certified by the exact disk union;
(b) rect   the rectangular lattice or strip cover (``--footprint rectangle``: the fewer of
           the lattice search and per-row 1-D interval covers over yaws every 5°, both strip
           directions, then moves, repair and prune), certified by the exact rectangle union;
(c) qgc    a QGroundControl-style survey grid with zero overlap, reimplemented from QGC's
           published Survey description: transects across the area's rotated bounding box,
           spaced by the footprint width (the image's long side across the track, QGC's
           landscape orientation), the first half a spacing in; each transect clipped to the
           area, turnarounds inside it; distance triggering every footprint height from the
           transect's entry, plus one at its exit if the last is more than half a footprint
           before it. Its coverage is certified by the same rectangle union (it is not 1.0
           at oblique edges: QGC does not promise it). Angle: the better of (b)'s yaw and 0°
           (as in the first run). ``c*`` is the same grid at the angle with the fewest
           triggers over 0°, 5°, …, 175° (with its own coverage: fewer photos, less seen).

``c100`` is the same grid as a QGC user sets it to see everything, with QGC's own options
(side and front overlap, "Turnaround dist" with "Images in turnarounds": each transect flown
past the area's edge, triggering all along): the setting with the fewest photos that the
rectangle union certifies at 100.00 % (:func:`_qgc_full`); its count, settings and mission
time. With zero overlap a lane whose centre line misses the area gets no transect (QGC clips
transects to the polygon), so the last strip of the 2 km square is never seen without some
side overlap.

``bound`` is ⌈A / (w·h)⌉, w × h the footprint: no set of footprints covers the area with
fewer. ``cpu s`` is the planning CPU time (user + sys) of (a) and (b); (a) runs under a CPU
limit (``--a-limit-s``) and is reported as not finished if it hits it.

Mission time (multirotor defaults): (a) and (b) stop at every photo, in the ETSP order
plan-survey writes with ``--planner etsp``; (c) flies each transect from rest to rest (photos
on the fly) and the connections between transects; all from and back to home (the area's
centroid, at the survey altitude). Ratios are against (c) and (a) of the same run.
"""
from __future__ import annotations

import argparse
import math
import platform
import resource
import signal
import sys
import time
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import LineString, box

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from plan_survey.io.geojson_in import load_terrain  # noqa: E402
from plan_survey.mission.coverage.flat import certify_flat  # noqa: E402
from plan_survey.mission.coverage.rect import certify_rectangles  # noqa: E402
from plan_survey.mission.tours.registry import plan_etsp_waypoints, stop_and_go_time_s  # noqa: E402
from plan_survey.mission.types import VantageSet  # noqa: E402
from plan_survey.mission.vantage.lattice import lattice_vantage_set  # noqa: E402
from plan_survey.mission.vantage.rect_lattice import rect_lattice_vantage_set  # noqa: E402
from plan_survey.models import Limits, Multirotor, catalogue_camera  # noqa: E402
from plan_survey.terrain.model import Terrain  # noqa: E402

CAMERAS = ("phantom-4-rtk", "zenmuse-p1-35mm")
VEHICLE = Multirotor()


def qgc_grid(region, camera, alt_m: float, angle_deg: float, turnaround_m: float = 0.0,
             side_pct: float = 0.0, front_pct: float = 0.0) -> tuple[np.ndarray, list]:
    """Trigger points (k, 2) and the transects [(a, b), ...] in flight order.
    ``turnaround_m`` > 0: QGC's "Turnaround dist" with "Images in turnarounds" — each
    transect flown that much past the area's edge at both ends, triggering all along;
    ``side_pct``/``front_pct``: QGC's image overlaps (lanes w·(1 − side) apart, triggers
    every h·(1 − front))."""
    w, h = camera.footprint_size_m(alt_m)
    w, h = w * (1.0 - side_pct / 100.0), h * (1.0 - front_pct / 100.0)
    psi = math.radians(angle_deg)
    fwd = np.array([math.sin(psi), math.cos(psi)])          # along the transects
    right = np.array([math.cos(psi), -math.sin(psi)])      # across
    c = np.asarray(shapely.get_coordinates(region))
    u, v = c @ right, c @ fwd
    pts, lanes = [], []
    k = 0
    uu = u.min() + w / 2
    while uu - w / 2 < u.max():
        a = uu * right + (v.min() - 1.0) * fwd
        b = uu * right + (v.max() + 1.0) * fwd
        cut = region.intersection(LineString([a, b]))
        segs = [g for g in shapely.get_parts(cut) if g.length > 0]
        segs.sort(key=lambda g: float(np.asarray(g.coords)[0] @ fwd))
        if k % 2:
            segs = [LineString(np.asarray(g.coords)[::-1]) for g in reversed(segs)]
        for g in segs:
            cc = np.asarray(g.coords)
            if (cc[-1] - cc[0]) @ fwd * (1 if k % 2 == 0 else -1) < 0:
                cc = cc[::-1]
            p0, p1 = cc[0], cc[-1]
            L = float(np.hypot(*(p1 - p0)))
            d = (p1 - p0) / L
            p0, p1, L = p0 - turnaround_m * d, p1 + turnaround_m * d, L + 2 * turnaround_m
            s = np.arange(0.0, L + 1e-9, h)
            if L - s[-1] > h / 2:
                s = np.append(s, L)
            pts.extend(p0 + np.outer(s, d))
            lanes.append((p0, p1))
        uu += w
        k += 1
    return np.array(pts, float).reshape(-1, 2), lanes


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


class _OutOfTime(Exception):
    pass


def _with_cpu_limit(limit_s: float, fn, *args):
    """fn(*args), or None if it used more than ``limit_s`` of CPU (ITIMER_PROF)."""
    def stop(signum, frame):
        raise _OutOfTime
    old = signal.signal(signal.SIGPROF, stop)
    signal.setitimer(signal.ITIMER_PROF, limit_s)
    try:
        return fn(*args)
    except _OutOfTime:
        return None
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)
        signal.signal(signal.SIGPROF, old)


def run_case(name, terrain, camera, gsd_cm, a_limit_s=1800.0):
    alt = camera.height_for_gsd_m(gsd_cm)
    lim = Limits(altitude_m=min(alt, 10_000.0), min_alt_m=1.0, max_alt_m=max(alt, 1.0))
    home = np.array([*terrain.home_xy_m, alt])
    w, h = camera.footprint_size_m(alt)
    out = {"case": name, "camera": camera.name, "alt_m": alt,
           "bound": math.ceil(terrain.region.area / (w * h) - 1e-9)}

    t0 = _cpu_s()
    cone = _with_cpu_limit(a_limit_s, lattice_vantage_set, terrain, camera, lim)
    out["a_cpu_s"] = _cpu_s() - t0
    if cone is None:
        out.update(a_n=None, a_cov=math.nan, a_mission_s=math.nan)
    else:
        out["a_n"] = len(cone)
        out["a_cov"] = certify_flat(cone, terrain, camera).fraction_seen
        out["a_mission_s"] = plan_etsp_waypoints(cone.points_m, home, VEHICLE, lim).time_s

    t0 = _cpu_s()
    rect = rect_lattice_vantage_set(terrain, camera, lim)
    out["b_cpu_s"] = _cpu_s() - t0
    out["b_n"] = len(rect)
    out["b_cov"] = certify_rectangles(rect, terrain, camera).fraction_seen
    out["b_mission_s"] = plan_etsp_waypoints(rect.points_m, home, VEHICLE, lim).time_s
    out["b_yaw"] = float(rect.notes["yaw_deg"])

    star = None
    for angle in np.arange(0.0, 180.0, 5.0):
        pts, _ = qgc_grid(terrain.region, camera, alt, float(angle))
        if star is None or len(pts) < len(star[0]):
            star = (pts, float(angle))
    vs = VantageSet(xy_m=star[0], alt_m=np.full(len(star[0]), alt),
                    footprint_radius_m=np.full(len(star[0]), camera.footprint_radius_m(alt)),
                    method="qgc-grid", yaw_deg=np.full(len(star[0]), star[1]))
    out["cs_n"], out["cs_angle"] = len(star[0]), star[1]
    out["cs_cov"] = certify_rectangles(vs, terrain, camera).fraction_seen
    best = None
    for angle in sorted({out["b_yaw"], 0.0}):
        pts, lanes = qgc_grid(terrain.region, camera, alt, angle)
        if best is None or len(pts) < len(best[0]):
            best = (pts, lanes, angle)
    pts, lanes, angle = best
    n = len(pts)
    vs = VantageSet(xy_m=pts, alt_m=np.full(n, alt),
                    footprint_radius_m=np.full(n, camera.footprint_radius_m(alt)),
                    method="qgc-grid", yaw_deg=np.full(n, angle))
    out["c_n"] = n
    out["c_cov"] = certify_rectangles(vs, terrain, camera).fraction_seen
    path = [home] + [np.array([*p, alt]) for a, b in lanes for p in (a, b)] + [home]
    out["c_mission_s"] = stop_and_go_time_s(np.array(path), VEHICLE)
    out["c_angle"] = angle
    out.update(_qgc_full(terrain, camera, alt, angle, home))
    return out


def _qgc_full(terrain, camera, alt, angle, home) -> dict:
    """(c100): the QGC grid at ``angle`` with the fewest photos that the rectangle union
    certifies at 100.00 %, over QGC's own settings — side and front overlap 0, 0.001 %, then
    2–30 % in steps of 2 %, turnaround 0, h/2, h, w or 2w with images in turnarounds — each counted exactly,
    certified when it has fewer photos than the best so far (None if none certifies)."""
    w, h = camera.footprint_size_m(alt)
    # 0.001 %: neighbours overlapping by 1e-5 of a footprint, what floating point needs for
    # a union to close the seams (plan-survey's own sets keep 3e-6); QGC accepts decimals
    steps = [0.0, 0.001] + list(range(2, 31, 2))
    grid = [(sp, fp, turn) for sp in steps for fp in steps
            for turn in (0.0, h / 2, h, w, 2 * w)]
    grid.sort(key=lambda g: (1.0 / ((1 - g[0] / 100) * (1 - g[1] / 100)), g[2]))
    best = None
    for sp, fp, turn in grid:
        pts, lanes = qgc_grid(terrain.region, camera, alt, angle, turn, sp, fp)
        if best is not None and len(pts) >= best[0]:
            continue
        vs = VantageSet(xy_m=pts, alt_m=np.full(len(pts), alt),
                        footprint_radius_m=np.full(len(pts), camera.footprint_radius_m(alt)),
                        method="qgc-grid", yaw_deg=np.full(len(pts), angle))
        if certify_rectangles(vs, terrain, camera).certified:
            best = (len(pts), sp, fp, turn, lanes)
    if best is None:
        return {"cf_n": None}
    n, sp, fp, turn, lanes = best
    path = [home] + [np.array([*p, alt]) for a, b in lanes for p in (a, b)] + [home]
    return {"cf_n": n, "cf_side": sp, "cf_front": fp, "cf_turn_m": turn,
            "cf_mission_s": stop_and_go_time_s(np.array(path), VEHICLE)}


def square_terrain(km: float, like: Terrain) -> Terrain:
    x0, y0 = like.home_xy_m
    s = km * 1000.0
    area = box(x0, y0, x0 + s, y0 + s)
    return Terrain(source=f"{km:g} km square", frame=like.frame, areas=[area],
                   home_xy_m=(x0 + s / 2, y0 + s / 2))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gsd-cm", type=float, default=1.5)
    ap.add_argument("--square-km", type=float, nargs="*", default=[],
                    help="also S km x S km squares (e.g. 2 5)")
    ap.add_argument("--a-limit-s", type=float, default=1800.0,
                    help="CPU limit of (a)'s generator per case (s)")
    args = ap.parse_args(argv)
    kat = load_terrain(str(Path(__file__).resolve().parents[1] / "examples"
                           / "katoomba-700x900.geojson"))
    cases = [("katoomba-700x900", kat)]
    for km in args.square_km:
        cases.append((f"square-{km:g}km", square_terrain(km, kat)))
    print(f"# bench/camera.py --gsd-cm {args.gsd_cm:g} --square-km "
          f"{' '.join(f'{k:g}' for k in args.square_km)}  ({platform.machine()}, Python "
          f"{platform.python_version()}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())})")
    print("| area | camera | alt m | bound | (a) cone n | (b) rect n | (c) qgc n | b/a | b/c | "
          "b/bound | cov a / b / c | time a / b / c min | yaw b, angle c | cpu s a / b | "
          "c* n, cov, angle | c100 n (side %, front %, turnaround m), time min | b/c100 |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, terrain in cases:
        for cam_name in CAMERAS:
            r = run_case(name, terrain, catalogue_camera(cam_name), args.gsd_cm,
                         args.a_limit_s)
            a_n = r["a_n"] if r["a_n"] is not None else f"not done in {args.a_limit_s:g} s"
            b_a = f"{r['b_n'] / r['a_n']:.3f}" if r["a_n"] else "—"
            print(f"| {r['case']} | {r['camera']} | {r['alt_m']:.1f} | {r['bound']} | {a_n} | "
                  f"{r['b_n']} | {r['c_n']} | {b_a} | {r['b_n'] / r['c_n']:.3f} | "
                  f"{r['b_n'] / r['bound']:.3f} | "
                  f"{100 * r['a_cov']:.4f} / {100 * r['b_cov']:.4f} / {100 * r['c_cov']:.4f} % | "
                  f"{r['a_mission_s'] / 60:.1f} / {r['b_mission_s'] / 60:.1f} / "
                  f"{r['c_mission_s'] / 60:.1f} | {r['b_yaw']:.1f}°, {r['c_angle']:.1f}° | "
                  f"{r['a_cpu_s']:.1f} / {r['b_cpu_s']:.1f} | {r['cs_n']}, "
                  f"{100 * r['cs_cov']:.4f} %, {r['cs_angle']:.0f}° | " + (
                      f"{r['cf_n']} ({r['cf_side']}, {r['cf_front']}, {r['cf_turn_m']:.1f}), "
                      f"{r['cf_mission_s'] / 60:.1f} | "
                      f"{r['b_n'] / r['cf_n']:.3f} |" if r["cf_n"] else "none found | — |"),
                  flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
