"""The ``plan-survey`` command.

  plan-survey TERRAIN [options]      plan, certify, write files; optionally upload or simulate
  plan-survey sim --uavs N ...       run simulated MAVLink vehicles until interrupted
  plan-survey inspect FILE           validate and summarise a .plan or .waypoints file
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

#: parameter limits checked before any planning (docs/terrain-input.md, "Limits")
MAX_SPEEDUP = 1000.0

# model field -> CLI flag, so parameter errors name what the user typed
_FLAG_OF_FIELD = {
    "fov_deg": "--fov", "min_alt_m": "--min-alt", "max_alt_m": "--max-alt",
    "altitude_m": "--altitude", "delta_m": "--delta", "separation_m": "--separation",
    "clearance_m": "--clearance", "speed_m_s": "--speed", "turn_radius_m": "--turn-radius",
    "bank_deg": "--bank-deg", "v_hor_m_s": "--v-hor", "a_hor_m_s2": "--a-hor",
    "v_ver_m_s": "--v-ver", "a_ver_m_s2": "--a-ver",
}


class _OneLineParser(argparse.ArgumentParser):
    """argparse that reports a usage error as one line and exit code 2."""

    def error(self, message: str):  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: {message} (see --help)\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    p = _OneLineParser(prog="plan-survey", description=(
        "Plan a certified-coverage UAV survey of TERRAIN (GeoJSON) and write MAVLink missions. "
        "Subcommands: 'plan-survey sim ...', 'plan-survey inspect FILE'."))
    p.add_argument("terrain", help="GeoJSON FeatureCollection (roles: area, obstacle, no-fly, home)")
    g = p.add_argument_group("terrain")
    g.add_argument("--dem", help="elevation model (GeoTIFF, SRTM .hgt, ESRI ASCII)")
    g.add_argument("--force", action="store_true", help="allow areas above 2,500 km²")
    g = p.add_argument_group("camera and vantage points")
    g.add_argument("--fov", type=float, default=60.0, help="camera cone full angle, deg (60)")
    g.add_argument("--altitude", type=float, help="fixed survey altitude AGL, m")
    g.add_argument("--min-alt", type=float, default=20.0, help="lowest altitude AGL, m (20)")
    g.add_argument("--max-alt", type=float, default=120.0, help="highest altitude AGL, m (120)")
    g.add_argument("--delta", type=float, help="neighbourhood radius δ, m (2)")
    g.add_argument("--separation", type=float,
                   help="min separation c1, m (5; with --delta: max(5, 2δ+1))")
    g.add_argument("--clearance", type=float,
                   help="min clearance c2, m (3; with --delta: max(3, δ+1))")
    g.add_argument("--method", default="auto", choices=["auto", "lattice", "colouring"],
                   help="vantage points: lattice (flat, open ground), colouring (obstacles, "
                        "DEM), auto picks (auto)")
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
    g.add_argument("--flavour", default="px4", choices=["px4", "ardupilot"],
                   help="autopilot the missions are for and that --simulate runs: px4 or "
                        "ardupilot (px4); --alt-frame terrain needs ardupilot")
    g.add_argument("--speedup", type=float, default=50.0, help="simulator clock speed-up (50)")
    g.add_argument("--plot", action="store_true", help="also write plan.png")
    g.add_argument("--json", action="store_true", help="print only the report as JSON")
    g.add_argument("--quiet", action="store_true", help="no progress, no summary")
    g.add_argument("--debug", action="store_true", help="show tracebacks")
    return p


def _models(args):
    """Camera, vehicle and limits from the arguments; pydantic errors become InputError."""
    from pydantic import ValidationError

    from .models import MAX_SEED, MAX_UAVS, Camera, FixedWing, Limits, Multirotor

    def only_given(**kw):
        return {k: v for k, v in kw.items() if v is not None}

    delta_m, separation_m, clearance_m, note = _margins(args)
    try:
        camera = Camera(fov_deg=args.fov)
        limits = Limits(min_alt_m=args.min_alt, max_alt_m=args.max_alt, altitude_m=args.altitude,
                        delta_m=delta_m, separation_m=separation_m, clearance_m=clearance_m)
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
    if args.altitude is not None and not (args.min_alt <= args.altitude <= args.max_alt):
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


def _progress(args):
    """The run's progress display on stderr (plan_survey.progress), or None when quiet, --json
    or not at a terminal."""
    from .progress import cli_progress
    return cli_progress(args)


def run_plan(args) -> int:
    from .io.geojson_in import load_terrain
    from .io.summary import plan_summary
    from .pipeline import plan_survey

    camera, vehicle, limits = _models(args)
    link_timeout_s = _link_timeout(args.link_timeout)
    upload_urls = _parse_urls(args.upload) if args.upload else None
    _check_alt_frame(args)
    signing_key = _check_output_and_key(args)
    terrain = load_terrain(args.terrain, force=args.force, dem_path=args.dem)
    plan = plan_survey(terrain, camera=camera, vehicle=vehicle, limits=limits, uavs=args.uavs,
                       fleet=args.fleet, method=args.method, planner=args.planner,
                       alt_frame=args.alt_frame, seed=args.seed, progress=_progress(args),
                       swap_s=args.swap_min * 60.0)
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


def _link_timeout(text: Optional[str]) -> Optional[float]:
    """--link-timeout S: a finite number of seconds > 0 (None: the size-derived default)."""
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        raise InputError("--link-timeout", f"expected seconds, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise InputError("--link-timeout", f"must be a finite number of seconds > 0, "
                                           f"got {text}")
    return value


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


def _parse_urls(text: str) -> list[str]:
    urls = [u.strip() for u in text.split(",")]
    if not all(urls):
        raise InputError("--upload", f"empty URL in '{text}'")
    return urls


def main(argv: Optional[Sequence[str]] = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    try:
        if argv and argv[0] == "sim":
            from .sim.cli import run_sim
            return int(run_sim(argv[1:]) or 0)
        if argv and argv[0] == "resume":
            from .io.resume import run_resume
            return int(run_resume(argv[1:]) or 0)
        if argv and argv[0] == "inspect":
            from .io.inspect import run_inspect
            return int(run_inspect(argv[1:]) or 0)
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
        sys.stderr.write(f"plan-survey: {exc}\n")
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
