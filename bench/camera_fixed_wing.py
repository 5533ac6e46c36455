"""Rectangle footprints on a fixed wing against the inscribed cone, at one GSD.

    python bench/camera_fixed_wing.py [--gsd-cm 1.5] [--turn-radius-m R] [--simulate]

For the Katoomba example and two catalogue cameras (DJI Phantom 4 RTK, DJI Zenmuse P1 35 mm)
at the altitude that gives the GSD at nadir, a fixed wing (18 m/s; ρ from a 30° bank unless
``--turn-radius-m``) plans the survey twice with ``plan_survey``:

(a) cone   ``footprint="cone"``: the cone inscribed in the footprint, any heading at the pass;
(b) rect   ``footprint="rectangle"``: lanes along the footprint yaw, every point passed on that
           heading or its reverse with straight leads of ρ, certified with the 3° yaw tolerance.

Printed: photos, tour length (km) and time (min, the tour alone), planning CPU (user + sys),
ratios b/a in the same run; with ``--simulate`` also the simulator's flown coverage from the
photos at their headings and the largest photo yaw error (b only: the cone has no yaw).
"""
from __future__ import annotations

import argparse
import platform
import resource
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from plan_survey.io.geojson_in import load_terrain  # noqa: E402
from plan_survey.models import FixedWing, Limits, catalogue_camera  # noqa: E402
from plan_survey.pipeline import plan_survey  # noqa: E402

CAMERAS = ("phantom-4-rtk", "zenmuse-p1-35mm")


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def run(terrain, camera, gsd_cm: float, vehicle: FixedWing, footprint: str, simulate: bool):
    alt = camera.height_for_gsd_m(gsd_cm)
    lim = Limits(altitude_m=alt, min_alt_m=min(20.0, alt), max_alt_m=max(120.0, alt))
    t0 = _cpu_s()
    plan = plan_survey(terrain, camera=camera, vehicle=vehicle, limits=lim,
                       footprint=footprint)
    cpu = _cpu_s() - t0
    tour = plan.fleet.tours[0]
    out = {"n": len(plan.vantage), "km": tour.length_m / 1000.0, "min": tour.time_s / 60.0,
           "cpu_s": cpu, "method": plan.certificate.method}
    if simulate:
        from plan_survey.sim.fleet_runner import simulate_and_certify
        flown = simulate_and_certify(plan, speedup=200.0)
        out["flown_cov"] = flown["coverage_fraction"]
        out["yaw_err"] = flown.get("photo_yaw_error_deg_max")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gsd-cm", type=float, default=1.5)
    ap.add_argument("--turn-radius-m", type=float, default=None)
    ap.add_argument("--simulate", action="store_true")
    args = ap.parse_args(argv)
    terrain = load_terrain(str(Path(__file__).resolve().parents[1] / "examples"
                               / "katoomba-700x900.geojson"))
    vehicle = FixedWing(turn_radius_m=args.turn_radius_m)
    print(f"# bench/camera_fixed_wing.py --gsd-cm {args.gsd_cm:g}"
          f"{' --simulate' if args.simulate else ''}  (ρ = {vehicle.min_turn_radius_m:.1f} m; "
          f"{platform.machine()}, Python {platform.python_version()}, "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())})")
    print("| camera | (a) cone n | (b) rect n | b/a n | km a / b | tour min a / b | b/a time | "
          "cpu s a / b | b certificate | flown b (photos), yaw error |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in CAMERAS:
        cam = catalogue_camera(name)
        a = run(terrain, cam, args.gsd_cm, vehicle, "cone", False)
        b = run(terrain, cam, args.gsd_cm, vehicle, "rectangle", args.simulate)
        flown = (f"{100 * b['flown_cov']:.4f} %, {b['yaw_err']:.2f}°" if args.simulate
                 else "—")
        print(f"| {name} | {a['n']} | {b['n']} | {b['n'] / a['n']:.3f} | {a['km']:.1f} / "
              f"{b['km']:.1f} | {a['min']:.1f} / {b['min']:.1f} | {b['min'] / a['min']:.3f} | "
              f"{a['cpu_s']:.1f} / {b['cpu_s']:.1f} | {b['method']} | {flown} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
