"""The ``plan-survey`` command.

  plan-survey TERRAIN [options]      plan, certify, write files; optionally upload or simulate
  plan-survey sim --uavs N ...       run simulated MAVLink vehicles until interrupted
  plan-survey inspect FILE           validate and summarise a .plan or .waypoints file
  plan-survey upload PLAN --to URL   upload written missions (home checked, verified)
  plan-survey resume PLAN_DIR ...    plan the rest after an aborted flight

Exit codes: 0 ok, 2 bad input, 3 coverage not certified, 4 upload or link failure.
Errors are one line on stderr; ``--debug`` shows the traceback.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Optional, Sequence

from .errors import InputError, PlanSurveyError
from .io.common_cli import OneLineParser, vehicle_urls
from .io.common_cli import link_timeout_s as parse_link_timeout_s

#: parameter limits checked before any planning (docs/terrain-input.md, "Limits")
MAX_SPEEDUP = 1000.0

# model field -> CLI flag, so parameter errors name what the user typed
_FLAG_OF_FIELD = {
    "fov_deg": "--fov", "sensor_width_mm": "--sensor-mm", "sensor_height_mm": "--sensor-mm",
    "focal_length_mm": "--focal-mm", "image_width_px": "--image-px",
    "image_height_px": "--image-px", "min_alt_m": "--min-alt", "max_alt_m": "--max-alt",
    "altitude_m": "--altitude", "delta_m": "--delta", "separation_m": "--separation",
    "clearance_m": "--clearance", "speed_m_s": "--speed", "turn_radius_m": "--turn-radius",
    "bank_deg": "--bank-deg", "v_hor_m_s": "--v-hor", "a_hor_m_s2": "--a-hor",
    "v_ver_m_s": "--v-ver", "a_ver_m_s2": "--a-ver",
    "overlap_front_pct": "--overlap", "overlap_side_pct": "--overlap",
}
# API parameter -> CLI flag: errors below the CLI name the field or parameter (``min_alt_m``,
# ``planner``); the CLI says which flag the user typed
_FLAG_OF_PARAMETER = {
    "uavs": "--uavs", "method": "--method", "fleet": "--fleet", "alt_frame": "--alt-frame",
    "planner": "--planner", "vehicle": "--vehicle", "urls": "--upload",
    "capture": "--capture", "flavour": "--flavour", "footprint": "--footprint", "yaw_deg": "--yaw",
    "tile_m": "--tile-km", "scheduler": "--scheduler", "workers": "--workers",
    "yaw_tolerance_deg": "--yaw-tolerance",
}


def _as_flag_error(exc: PlanSurveyError) -> PlanSurveyError:
    """An InputError naming a model field or API parameter, renamed to the CLI flag."""
    if not isinstance(exc, InputError):
        return exc
    flag = _FLAG_OF_FIELD.get(exc.source) or _FLAG_OF_PARAMETER.get(exc.source)
    return InputError(flag, exc.problem, exc.feature_index) if flag else exc


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="plan-survey", description=(
        "Plan a certified-coverage UAV survey of TERRAIN (GeoJSON, KML/KMZ, shapefile, "
        "GeoPackage) and write MAVLink missions. "
        "Subcommands: 'plan-survey sim ...', 'plan-survey inspect FILE', "
        "'plan-survey upload PLAN_DIR|FILE --to URL'."))
    p.add_argument("terrain", help="GeoJSON, KML/KMZ, shapefile (.shp, .zip) or GeoPackage "
                   "(roles: area, obstacle, no-fly, home)")
    g = p.add_argument_group("terrain")
    g.add_argument("--role-field", default="role", metavar="NAME",
                   help="property holding each feature's role (role)")
    g.add_argument("--height-field", default="height_m", metavar="NAME",
                   help="property holding an obstacle's height in m (height_m)")
    g.add_argument("--obstacles", action="append", default=[], metavar="FILE",
                   help="extra file whose every feature is an obstacle (repeatable)")
    g.add_argument("--no-fly", action="append", default=[], metavar="FILE",
                   help="extra file whose every feature is a no-fly zone (repeatable)")
    g.add_argument("--dem", help="elevation model (GeoTIFF, SRTM .hgt, ESRI ASCII)")
    g.add_argument("--force", action="store_true", help="allow areas above 2,500 km²")
    g = p.add_argument_group("camera and vantage points")
    g.add_argument("--fov", type=float, help="camera cone full angle, deg (60)")
    g.add_argument("--camera", metavar="NAME",
                   help="a rectangular survey camera from the catalogue (docs/camera.md); "
                        "planned with the cone inscribed in its footprint")
    g.add_argument("--sensor-mm", type=float, nargs=2, metavar=("W", "H"),
                   help="rectangular camera: sensor width and height, mm")
    g.add_argument("--focal-mm", type=float, metavar="F", help="rectangular camera: focal "
                                                                "length, mm")
    g.add_argument("--image-px", type=int, nargs=2, metavar=("W", "H"),
                   help="rectangular camera: image width and height, pixels")
    g.add_argument("--gsd-cm", type=float, metavar="X",
                   help="ground sample distance to meet, cm/px: the highest altitude AGL "
                        "becomes the one that gives it at nadir (needs a rectangular camera)")
    g.add_argument("--footprint", default="cone", choices=["cone", "rectangle"],
                   help="footprint model: the cone (inscribed in a rectangular camera's "
                        "footprint) or, for a rectangular camera on flat open ground, its "
                        "rectangles on a lattice at one yaw (cone)")
    g.add_argument("--yaw", type=float, metavar="DEG",
                   help="with --footprint rectangle: the footprints' yaw, compass degrees "
                        "(default: searched)")
    g.add_argument("--yaw-tolerance", type=float, metavar="DEG",
                   help="with --footprint rectangle: the footprint yaw error, degrees either "
                        "way, that the plan and its certificate allow (default 3 on a fixed "
                        "wing, whose heading at each pass is flown, not commanded; 0 on a "
                        "multirotor)")
    g.add_argument("--overlap", type=float, nargs=2, metavar=("FRONT", "SIDE"),
                   help="with --footprint rectangle: photogrammetric overlaps in percent "
                        "(front along the image height, side across it) for stitched maps; "
                        "planned and certified with the footprints shrunk by them")
    g.add_argument("--capture", default="photo", choices=["photo", "video", "none"],
                   help="camera items in the missions: one photo per vantage point, video "
                        "from the first to the last, or none (photo)")
    g.add_argument("--altitude", type=float, help="fixed survey altitude AGL, m")
    g.add_argument("--min-alt", type=float, default=20.0, help="lowest altitude AGL, m (20)")
    g.add_argument("--max-alt", type=float, default=120.0, help="highest altitude AGL, m (120)")
    g.add_argument("--delta", type=float, help="neighbourhood radius δ, m (2)")
    g.add_argument("--separation", type=float,
                   help="min separation c1, m (5; with --delta: max(5, 2δ+1))")
    g.add_argument("--clearance", type=float,
                   help="min clearance c2, m (3; with --delta: max(3, δ+1))")
    g.add_argument("--robust-los", action="store_true",
                   help="with obstacles or a DEM: certify line of sight from every camera "
                        "position within δ of each point (what a photo taken on the pass is "
                        "sure to see), not at the points alone; slower (docs/terrain.md)")
    g.add_argument("--method", default="auto", choices=["auto", "lattice", "colouring"],
                   help="vantage points: lattice (flat, open ground), colouring (obstacles, "
                        "DEM), auto picks (auto)")
    g = p.add_argument_group("tiling over Dask (large areas; docs/tiling.md)")
    g.add_argument("--tiles", default=None, choices=["auto", "off"],
                   help="plan the vantage points over square tiles in parallel, seams "
                        "repaired and the whole area certified: auto sizes tiles to ~300 "
                        "points (off)")
    g.add_argument("--tile-km", type=float, metavar="K",
                   help="tile side, km (implies --tiles auto with that size)")
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="a running Dask scheduler, e.g. tcp://10.0.0.5:8786 (default: a "
                        "local cluster on this machine's cores)")
    g.add_argument("--workers", type=int, metavar="N",
                   help="local cluster workers (default: one per core)")
    g = p.add_argument_group("vehicle and tours")
    g.add_argument("--vehicle", default="multirotor", choices=["multirotor", "fixed-wing"])
    g.add_argument("--planner", default="auto",
                   help="auto | etsp | som | tos (multirotor); auto | csa | alternating | spiral | best (fixed-wing)")
    g.add_argument("--uavs", type=int, default=1, help="number of UAVs (1)")
    g.add_argument("--fleet", default="shared-loop", choices=["shared-loop", "partition"])
    g.add_argument("--speed", type=float, help="fixed-wing airspeed, m/s (18)")
    g.add_argument("--turn-radius", type=float, help="fixed-wing minimum turn radius ρ, m")
    g.add_argument("--bank-deg", type=float, help="fixed-wing bank angle φ; ρ = v²/(g·tan φ)")
    g.add_argument("--v-hor", type=float, help="multirotor horizontal speed limit, m/s (10)")
    g.add_argument("--a-hor", type=float, help="multirotor horizontal acceleration, m/s² (2)")
    g.add_argument("--v-ver", type=float, help="vertical speed limit, m/s (3)")
    g.add_argument("--a-ver", type=float, help="multirotor vertical acceleration, m/s² (1)")
    g.add_argument("--endurance-min", type=float, metavar="M",
                   help="flight time of a full battery, minutes: longer tours are split "
                        "into sorties (default: unlimited, one flight per tour)")
    g.add_argument("--reserve-pct", type=float, default=20.0, metavar="P",
                   help="share of the endurance kept in reserve, %% (20)")
    g.add_argument("--swap-min", type=float, default=2.0, metavar="S",
                   help="battery swap between two sorties of one UAV, minutes (2)")
    g.add_argument("--seed", type=int, default=0,
                   help="seed of the randomised steps; the same input and seed give the same "
                        "files (0)")
    g = p.add_argument_group("output and vehicles")
    g.add_argument("--out", default="plan-out", help="output directory (./plan-out)")
    g.add_argument("--alt-frame", default="relative", choices=["relative", "amsl", "terrain"],
                   help="mission altitude reference (relative to home)")
    g.add_argument("--upload", help="pymavlink URL(s), comma-separated: uav-k goes to the k-th")
    g.add_argument("--signing-key", help="file with a 32-byte MAVLink 2 signing key")
    g.add_argument("--link-timeout", metavar="S",
                   help="overall deadline of each vehicle's mission upload and verifying "
                        "download, seconds (default 20 s + 1 s per mission item)")
    g.add_argument("--simulate", action="store_true",
                   help="fly the plan in the built-in simulator over UDP loopback")
    g.add_argument("--flavour", default=None, choices=["px4", "ardupilot"],
                   help="autopilot the missions are for and that --simulate runs: px4 or "
                        "ardupilot (px4); --alt-frame terrain needs ardupilot; given, each "
                        "mission must fit the flavour's mission capacity (docs/upload.md)")
    g.add_argument("--mission-capacity", type=int, metavar="N",
                   help="mission items the autopilot stores; a longer mission is refused "
                        "(default with --flavour: px4 500, ardupilot 718 copter / 724 plane)")
    g.add_argument("--speedup", type=float, default=50.0, help="simulator clock speed-up (50)")
    g.add_argument("--plot", action="store_true", help="also write plan.png")
    g.add_argument("--json", action="store_true", help="print only the report as JSON")
    g.add_argument("--quiet", action="store_true", help="no progress, no summary")
    g.add_argument("--debug", action="store_true", help="show tracebacks")
    return p


def _models(args):
    """Camera, vehicle and limits from the arguments; pydantic errors become InputError."""
    from pydantic import ValidationError

    from .models import MAX_SEED, MAX_UAVS, FixedWing, Limits, Multirotor

    def only_given(**kw):
        return {k: v for k, v in kw.items() if v is not None}

    delta_m, separation_m, clearance_m, note = _margins(args)
    try:
        camera = _camera(args)
        max_alt_m = _gsd_ceiling(args, camera)
        limits = Limits(min_alt_m=args.min_alt, max_alt_m=max_alt_m, altitude_m=args.altitude,
                        delta_m=delta_m, separation_m=separation_m, clearance_m=clearance_m,
                        robust_los=args.robust_los)
        if args.vehicle == "fixed-wing":
            vehicle = FixedWing(**only_given(speed_m_s=args.speed, turn_radius_m=args.turn_radius,
                                             bank_deg=args.bank_deg, v_ver_m_s=args.v_ver))
        else:
            vehicle = Multirotor(**only_given(v_hor_m_s=args.v_hor, a_hor_m_s2=args.a_hor,
                                              v_ver_m_s=args.v_ver, a_ver_m_s2=args.a_ver))
        vehicle = _with_endurance(vehicle, args)
    except ValidationError as exc:
        err = exc.errors()[0]
        msg = err["msg"].removeprefix("Value error, ")
        if err["loc"]:
            flag = _FLAG_OF_FIELD.get(str(err["loc"][0]), str(err["loc"][0]))
            msg = f"{msg}, got {err['input']!r}"
        else:  # a cross-field rule: its message names the fields; name the first flag
            named = sorted((msg.find(f), f) for f in _FLAG_OF_FIELD if f in msg)
            flag = _FLAG_OF_FIELD[named[0][1]] if named else "parameters"
        for field, field_flag in _FLAG_OF_FIELD.items():
            msg = msg.replace(field, field_flag)
        raise InputError(flag, msg) from None
    if args.altitude is not None and not (args.min_alt <= args.altitude <= limits.max_alt_m):
        if args.gsd_cm is not None and args.altitude > limits.max_alt_m:
            raise InputError("--altitude", f"{args.altitude} m is above {limits.max_alt_m:.2f} m, "
                                           f"the highest altitude with --gsd-cm {args.gsd_cm}")
        raise InputError("--altitude", f"{args.altitude} m is outside [--min-alt {args.min_alt}, "
                                       f"--max-alt {args.max_alt}] m")
    if args.uavs < 1:
        raise InputError("--uavs", f"need at least one UAV, got {args.uavs}")
    if args.uavs > MAX_UAVS:
        raise InputError("--uavs", f"at most {MAX_UAVS} UAVs per plan, got {args.uavs} "
                                   "(split the area into several plans)")
    if not 0 <= args.seed <= MAX_SEED:
        raise InputError("--seed", f"must be an integer in [0, {MAX_SEED}] (2^32 - 1), "
                                   f"got {args.seed}")
    if not (math.isfinite(args.speedup) and 0 < args.speedup <= MAX_SPEEDUP):
        raise InputError("--speedup", f"must be in (0, {MAX_SPEEDUP:g}], got {args.speedup}")
    if note and not args.quiet:
        sys.stderr.write(f"plan-survey: {note}\n")
    return camera, vehicle, limits


def _camera(args):
    """:func:`_camera_of_flags` with the --overlap percentages."""
    camera = _camera_of_flags(args)
    if args.overlap is None:
        return camera
    if args.footprint != "rectangle":
        raise InputError("--overlap", "only with --footprint rectangle")
    front, side = args.overlap
    from .models import MAX_OVERLAP_PCT
    for v in (front, side):
        if not (math.isfinite(v) and 0.0 <= v <= MAX_OVERLAP_PCT):
            raise InputError("--overlap", f"percentages must be within 0..{MAX_OVERLAP_PCT:g}, "
                                          f"got {v}")
    return camera.model_copy(update={"overlap_front_pct": front, "overlap_side_pct": side})


def _camera_of_flags(args):
    """The camera of the flags: the thesis cone (--fov, 60 deg by default), a catalogue camera
    (--camera NAME) or one given in full (--sensor-mm W H --focal-mm F --image-px W H)."""
    from .models import Camera, camera_catalogue, catalogue_camera

    full = [args.sensor_mm, args.focal_mm, args.image_px]
    if args.camera is not None and any(v is not None for v in full):
        raise InputError("--camera", "give a catalogue camera or --sensor-mm/--focal-mm/"
                                     "--image-px, not both")
    if args.fov is not None and (args.camera is not None or any(v is not None for v in full)):
        raise InputError("--fov", "a rectangular camera's field of view follows from its "
                                  "sensor and lens: drop --fov")
    if args.camera is not None:
        names = camera_catalogue()
        key = args.camera.strip().lower()
        if key not in names:
            raise InputError("--camera", f"unknown camera '{args.camera}'; choose from "
                                         f"{', '.join(sorted(names))}")
        return catalogue_camera(key)
    if any(v is not None for v in full):
        flags = ("--sensor-mm", "--focal-mm", "--image-px")
        missing = [f for f, v in zip(flags, full) if v is None]
        if missing:
            raise InputError(missing[0], "a rectangular camera needs --sensor-mm W H, "
                                         "--focal-mm F and --image-px W H")
        return Camera(sensor_width_mm=args.sensor_mm[0], sensor_height_mm=args.sensor_mm[1],
                      focal_length_mm=args.focal_mm, image_width_px=args.image_px[0],
                      image_height_px=args.image_px[1])
    return Camera(fov_deg=60.0 if args.fov is None else args.fov)


def _yaw(args) -> Optional[float]:
    if args.yaw is None:
        return None
    if args.footprint != "rectangle":
        raise InputError("--yaw", "only with --footprint rectangle")
    if not math.isfinite(args.yaw):
        raise InputError("--yaw", f"must be a finite number of degrees, got {args.yaw}")
    return args.yaw % 360.0


def _yaw_tolerance(args) -> Optional[float]:
    if args.yaw_tolerance is None:
        return None
    if args.footprint != "rectangle":
        raise InputError("--yaw-tolerance", "only with --footprint rectangle")
    return args.yaw_tolerance


def _gsd_ceiling(args, camera) -> float:
    """--max-alt, lowered by --gsd-cm to the highest altitude AGL that gives that GSD."""
    if args.gsd_cm is None:
        return args.max_alt
    if not camera.is_rectangular:
        raise InputError("--gsd-cm", "needs a rectangular camera (--camera NAME, or "
                                     "--sensor-mm/--focal-mm/--image-px)")
    if not (math.isfinite(args.gsd_cm) and args.gsd_cm > 0):
        raise InputError("--gsd-cm", f"must be a finite number of cm/px > 0, got {args.gsd_cm}")
    ceiling = camera.height_for_gsd_m(args.gsd_cm)
    if ceiling < args.min_alt:
        raise InputError("--gsd-cm", f"{args.gsd_cm} cm/px needs an altitude of at most "
                                     f"{ceiling:.2f} m, below --min-alt {args.min_alt} m")
    return min(args.max_alt, ceiling)


def _with_endurance(vehicle, args):
    """--endurance-min, --reserve-pct, --swap-min checked and put on the vehicle."""
    end = getattr(args, "endurance_min", None)
    reserve = getattr(args, "reserve_pct", 20.0)
    swap = getattr(args, "swap_min", 2.0)
    if end is not None and not (math.isfinite(end) and 0 < end <= 48 * 60):
        raise InputError("--endurance-min", f"must be minutes in (0, 2880], got {end}")
    if not (math.isfinite(reserve) and 0 <= reserve < 100):
        raise InputError("--reserve-pct", f"must be a percentage in [0, 100), got {reserve}")
    if not (math.isfinite(swap) and 0 <= swap <= 24 * 60):
        raise InputError("--swap-min", f"must be minutes in [0, 1440], got {swap}")
    if end is None:
        return vehicle
    return vehicle.model_copy(update={"endurance_s": end * 60.0,
                                      "reserve_fraction": reserve / 100.0})


def _margins(args) -> tuple[float, float, float, Optional[str]]:
    """δ, c1, c2 from the flags. Without --delta they are the defaults (2, 5, 3 m) or what was
    given. With --delta and without --separation/--clearance, the missing ones follow δ so
    that c1 > 2δ and c2 > δ hold: c1 = max(5, 2δ+1), c2 = max(3, δ+1); a one-line note on
    stderr says what was derived (the returned note; printed unless --quiet, once every
    parameter is valid)."""
    from .models import Limits

    defaults = Limits.model_fields
    sep0 = float(defaults["separation_m"].default)
    clr0 = float(defaults["clearance_m"].default)
    if args.delta is None:
        return (float(defaults["delta_m"].default),
                sep0 if args.separation is None else args.separation,
                clr0 if args.clearance is None else args.clearance, None)
    delta = args.delta
    separation, clearance = args.separation, args.clearance
    derived = []
    if math.isfinite(delta) and delta > 0:  # else Limits names --delta
        if separation is None:
            separation = max(sep0, 2.0 * delta + 1.0)
            if separation != sep0:
                derived.append(f"separation set to {separation:g} m")
        if clearance is None:
            clearance = max(clr0, delta + 1.0)
            if clearance != clr0:
                derived.append(f"clearance to {clearance:g} m" if derived
                               else f"clearance set to {clearance:g} m")
    note = (f"delta {delta:g} m: {', '.join(derived)} (c1 > 2δ, c2 > δ; give "
            "--separation/--clearance to choose)") if derived else None
    return (delta, sep0 if separation is None else separation,
            clr0 if clearance is None else clearance, note)


def _tiling(args) -> dict:
    """The tiling arguments of plan_survey from --tiles, --tile-km, --scheduler, --workers."""
    on = args.tiles == "auto" or args.tile_km is not None
    if args.tile_km is not None:
        if args.tiles == "off":
            raise InputError("--tile-km", "contradicts --tiles off")
        if not (math.isfinite(args.tile_km) and 0 < args.tile_km <= 1000):
            raise InputError("--tile-km", f"must be a tile side in km in (0, 1000], got "
                                          f"{args.tile_km}")
    if not on:
        for flag, value in (("--scheduler", args.scheduler), ("--workers", args.workers)):
            if value is not None:
                raise InputError(flag, "only with --tiles auto or --tile-km K")
        return {}
    if args.workers is not None and args.workers < 1:
        raise InputError("--workers", f"need at least one worker, got {args.workers}")
    if args.workers is not None and args.scheduler is not None:
        raise InputError("--workers", "sizes the local cluster: not with --scheduler")
    return {"tile_m": "auto" if args.tile_km is None else args.tile_km * 1000.0,
            "scheduler": args.scheduler, "workers": args.workers}


def _progress(args):
    """The run's progress on stderr (plan_survey.progress): a live display at a terminal,
    plain log lines otherwise, None with --quiet or --json."""
    from .progress import cli_progress
    return cli_progress(args)


def run_plan(args) -> int:
    from .io.summary import plan_summary
    from .io.terrain_in import load_terrain
    from .pipeline import plan_survey

    args.flavour_given = args.flavour is not None
    args.flavour = args.flavour or "px4"
    if args.mission_capacity is not None and args.mission_capacity < 1:
        raise InputError("--mission-capacity", f"must be at least 1, got "
                                               f"{args.mission_capacity}")
    camera, vehicle, limits = _models(args)
    link_timeout_s = parse_link_timeout_s(args.link_timeout)
    upload_urls = vehicle_urls(args.upload, "--upload") if args.upload else None
    _check_alt_frame(args)
    tiling = _tiling(args)
    signing_key = _check_output_and_key(args)
    terrain = load_terrain(args.terrain, force=args.force, dem_path=args.dem,
                           role_field=args.role_field, height_field=args.height_field,
                           obstacles=args.obstacles, no_fly=args.no_fly)
    plan = plan_survey(terrain, camera=camera, vehicle=vehicle, limits=limits, uavs=args.uavs,
                       fleet=args.fleet, method=args.method, planner=args.planner,
                       alt_frame=args.alt_frame, seed=args.seed, progress=_progress(args),
                       capture=args.capture, flavour=args.flavour,
                       footprint=args.footprint, yaw_deg=_yaw(args),
                       yaw_tolerance_deg=_yaw_tolerance(args),
                       swap_s=args.swap_min * 60.0, **tiling)
    _check_capacity(args, plan.missions)
    # with sorties, each UAV gets its first flight; the next ones are uploaded after a swap
    first_flights = [m for m in plan.missions if m.sortie in (None, 1)]
    if upload_urls is not None and len(upload_urls) != len(first_flights):
        raise InputError("--upload", f"{len(upload_urls)} URL(s) for {len(first_flights)} "
                                     f"mission(s): give one URL per UAV")
    if args.simulate:
        from .sim.fleet_runner import simulate_and_certify
        plan.flown = simulate_and_certify(plan, flavour=args.flavour, speedup=args.speedup,
                                          progress=_progress(args),
                                          link_timeout_s=link_timeout_s)
        _check_flown_coverage(plan, args)
        flown_safety = plan.flown.get("path_safety") or {}
        if not flown_safety.get("certified", True):
            from .errors import PathNotCertified
            worst = flown_safety.get("worst_sample") or {}
            raise PathNotCertified(
                f"the simulated flight of uav-{worst.get('uav', '?')} came within "
                f"{flown_safety.get('min_clearance_m')} m of an obstacle, the terrain or a "
                f"no-fly zone at {worst.get('xyz_m')} (needs ≥ "
                f"{flown_safety.get('required_min_clearance_m')} m)",
                flown_safety.get("unsafe_samples", 1))
    from .io.report import write_plan
    from .progress import announce, close_cli_progress
    announce(_progress(args), "writing files")
    extra = {}
    if args.plot:  # part of the one output set: written all or nothing with the rest
        from .io.plot import write_plot
        extra["plan.png"] = lambda path: write_plot(plan, path)
    written = write_plan(plan, Path(args.out), extra=extra)
    if upload_urls is not None:
        from .mavlink.link import upload_missions
        upload_missions(upload_urls, first_flights, signing_key=signing_key,
                        progress=_progress(args), link_timeout_s=link_timeout_s)
    close_cli_progress(args)
    if args.json:
        print((Path(args.out) / "report.json").read_text(encoding="utf-8"), end="")
    elif not args.quiet:
        print(plan_summary(plan, written, uploaded_to=upload_urls))
    return 0


def _check_capacity(args, missions) -> None:
    """With --flavour or --mission-capacity, every mission fits the autopilot's storage
    (items on the wire: ArduPilot's home at seq 0 counts), else InputError before anything
    is written: refused, never truncated."""
    if not args.flavour_given and args.mission_capacity is None:
        return
    from .mavlink.enums import mission_capacity, wire_item_count
    for m in missions:
        n = wire_item_count(len(m.items), args.flavour)
        limit = args.mission_capacity or mission_capacity(args.flavour, m.vehicle_kind)
        if n > limit:
            flag = "--mission-capacity" if args.mission_capacity else "--flavour"
            whose = (f"--mission-capacity {limit}" if args.mission_capacity else
                     f"the {args.flavour} mission capacity of {limit} items (docs/upload.md)")
            raise InputError(flag, f"uav-{m.uav_id}'s mission is {n} items on the vehicle, "
                                   f"over {whose}: refused, nothing written (never "
                                   f"truncated); use --fleet partition with more --uavs, a "
                                   f"higher --altitude (fewer vantage points) or a smaller area")


def _check_flown_coverage(plan, args) -> None:
    """Exit 3 (FlownCoverageNotCertified) when the simulated flight's photos do not see the
    whole area. The planned certificate is δ-robust (``certificate.delta_robust_m``): every
    photo taken within δ of its vantage point sees what the point was credited with. Only a
    line-of-sight certificate that holds at the vantage points alone (not δ-robust, e.g. a
    hand-built plan) turns the shortfall of a flight that photographed every vantage point
    into one warning line instead (the report and summary still say the flown coverage is
    not certified)."""
    f = plan.flown
    if f.get("coverage_certified", True):
        return
    from .mission.items import capture_summary
    expected = capture_summary(plan.missions)["photo_count"]
    all_taken = (f.get("coverage_basis") == "video"
                 or (expected > 0 and f.get("nadir_photos", 0) >= expected))
    los = bool(plan.terrain.obstacles) or not plan.terrain.is_flat
    if los and all_taken and getattr(plan.certificate, "delta_robust_m", None) is None:
        if not args.quiet:
            sys.stderr.write(
                f"plan-survey: warning: flown coverage {100 * f['coverage_fraction']:.4f} % "
                "from the photos: with obstacles or a DEM the coverage certificate holds at "
                "the vantage points, not for every position within delta of them\n")
        return
    from .errors import FlownCoverageNotCertified
    raise FlownCoverageNotCertified(f["uncovered_area_m2"], f["coverage_fraction"],
                                    f.get("nadir_photos", 0))


def _check_alt_frame(args) -> None:
    """Altitude frames a real autopilot would misread are refused before planning."""
    if args.alt_frame == "terrain" and args.flavour == "px4":
        raise InputError("--alt-frame", "terrain frames are rejected by PX4 missions "
                                        "(MAV_MISSION_UNSUPPORTED_FRAME); use relative or amsl, "
                                        "or --flavour ardupilot for an ArduPilot vehicle")
    if args.alt_frame == "amsl" and not args.dem:
        raise InputError("--alt-frame", "amsl needs --dem: without an elevation model the "
                                        "ground altitude is unknown (use relative)")


def _check_output_and_key(args) -> Optional[bytes]:
    """Before any planning: ``--out`` can receive the plan, and the ``--signing-key`` file
    is a valid key (read and returned; one warning line if group or others can read it)."""
    from .io.output_dir import check_output_dir
    check_output_dir(args.out)
    if args.signing_key is None:
        return None
    from .io.signing_key import read_signing_key, shared_key_warning
    key, shared = read_signing_key(args.signing_key)
    if shared:
        sys.stderr.write(shared_key_warning(args.signing_key) + "\n")
    return key


def main(argv: Optional[Sequence[str]] = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    try:
        if argv and argv[0] == "sim":
            from .sim.cli import run_sim
            return int(run_sim(argv[1:]) or 0)
        if argv and argv[0] == "resume":
            from .io.resume_cli import run_resume
            return int(run_resume(argv[1:]) or 0)
        if argv and argv[0] == "inspect":
            from .io.inspect import run_inspect
            return int(run_inspect(argv[1:]) or 0)
        if argv and argv[0] == "upload":
            from .io.upload_cli import run_upload
            return int(run_upload(argv[1:]) or 0)
        try:
            args = build_parser().parse_args(argv)
        except SystemExit as exc:  # --help (0) or a usage error, already reported (2)
            return int(exc.code or 0)
        return run_plan(args)
    except PlanSurveyError as exc:
        from .progress import close_all
        close_all()
        if debug:
            raise
        sys.stderr.write(f"plan-survey: {_as_flag_error(exc)}\n")
        return exc.exit_code
    except KeyboardInterrupt:
        sys.stderr.write("plan-survey: interrupted\n")
        return 130
    except BrokenPipeError:
        return _closed_pipe()


def _closed_pipe() -> int:
    """stdout's reader went away (``plan-survey inspect FILE | head``): stop quietly, as
    Unix tools do; point stdout at /dev/null so the interpreter's final flush is silent."""
    import os
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    return 141  # 128 + SIGPIPE, what a shell reports for a tool killed by the signal


if __name__ == "__main__":
    raise SystemExit(main())
