"""``plan-survey upload PLAN_DIR|FILE --to URL[,URL…]``: send written missions, no re-planning.

What is uploaded: a plan directory written by plan-survey (its ``report.json`` lists each
UAV's files; the ``.plan`` is sent, else the ``.waypoints``), or one ``.plan`` /
``.waypoints`` file from anyone (SimpleItems only: a QGroundControl ComplexItem whose items
the file does not save cannot be sent). The files are read with the ``inspect`` reader
(:func:`.inspect.read_mission_file`); mission k goes to the k-th URL.

Order, so that nothing reaches a vehicle unless everything checked out:

1. the plan, the URLs, ``--link-timeout``, ``--signing-key`` and the tolerances are read and
   checked (exit 2, one line, nothing sent); with ``--flavour`` or ``--mission-capacity``
   each mission must fit the autopilot's storage (exit 2: refused, never truncated);
2. every vehicle is connected (heartbeat), its flavour checked against ``--flavour``, and
   its HOME_POSITION read (asked for with MAV_CMD_REQUEST_MESSAGE if not streamed);
3. each vehicle's home is compared with the plan's (``plannedHomePosition`` / WPL line 0):
   farther than ``--home-tolerance-m`` horizontally, or (where both altitudes are known)
   more than ``--home-alt-tolerance-m`` apart in altitude, or no home at all, refuses the
   whole upload with exit 4 naming the vehicle, both homes and the distance — nothing is
   sent to any vehicle — unless ``--force``;
4. all missions are uploaded concurrently, each verified by a download
   (:meth:`..mavlink.link.MavlinkLink.upload_mission`); a vehicle's MAV_MISSION_NO_SPACE
   or any other refusal is exit 4 naming it. Success is reported only for a vehicle that
   acknowledged the whole mission and returned it unchanged.

Why 50 m by default: the check is there to catch the wrong site, the wrong plan or a home
set somewhere else (a vehicle booted in the workshop, a stale home): errors of hundreds of
metres or kilometres. GNSS puts a home within a few metres (tens with a poor fix at boot),
so a bound near the GNSS error would refuse good uploads. Within the bound the vehicle
takes off from and returns to its own home, not the planned one: the take-off and return
legs were certified from the planned home, so near obstacles give a tighter
``--home-tolerance-m`` (docs/upload.md). 20 m in altitude: SRTM-class DEMs state about
16 m absolute vertical accuracy (90 %), and GNSS altitude adds a few metres.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

from ..errors import InputError, LinkError, PlanSurveyError
from ..mavlink import enums as mav
from ..mission.types import Mission

DEFAULT_HOME_TOLERANCE_M = 50.0
DEFAULT_HOME_ALT_TOLERANCE_M = 20.0
#: report.json of a plan directory read at most this large (ours are a few kB)
_MAX_REPORT_BYTES = 64 * 2**20
_FLAVOURS = ("px4", "ardupilot")


@dataclass
class PlannedMission:
    """One UAV's mission as read from its file."""

    uav_id: int
    path: str
    mission: Mission
    #: (lat, lon, alt AMSL or NaN) of the plan's home, and whether the altitude is known
    home: tuple[float, float, float]
    home_alt_known: bool


class _OneLineParser(argparse.ArgumentParser):
    def error(self, message: str):  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: {message} (see --help)\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    p = _OneLineParser(prog="plan-survey upload", description=(
        "Upload missions already written by plan-survey (a plan directory) or one "
        ".plan/.waypoints file, without re-planning: the vehicles' homes are checked "
        "against the plan's first, every upload is verified by download."))
    p.add_argument("plan", metavar="PLAN_DIR|FILE",
                   help="a plan directory (with report.json) or a .plan/.waypoints file")
    p.add_argument("--to", required=True, metavar="URL[,URL…]",
                   help="pymavlink URL(s), comma-separated: uav-k's mission goes to the k-th")
    p.add_argument("--signing-key", metavar="FILE",
                   help="file with a 32-byte MAVLink 2 signing key")
    p.add_argument("--link-timeout", metavar="S",
                   help="overall deadline of each vehicle's upload and verifying download, "
                        "seconds (default 20 s + 1 s per mission item)")
    p.add_argument("--flavour", choices=_FLAVOURS,
                   help="the autopilot expected: a vehicle of another flavour is refused, "
                        "and each mission must fit this flavour's mission capacity")
    p.add_argument("--mission-capacity", type=int, metavar="N",
                   help="items the autopilot stores (default with --flavour: px4 500, "
                        "ardupilot 718 copter / 724 plane)")
    p.add_argument("--home-tolerance-m", type=float, default=DEFAULT_HOME_TOLERANCE_M,
                   metavar="M", help="largest horizontal distance between the vehicle's "
                                     "home and the plan's (50 m)")
    p.add_argument("--home-alt-tolerance-m", type=float, default=DEFAULT_HOME_ALT_TOLERANCE_M,
                   metavar="M", help="largest altitude difference between the homes, where "
                                     "the plan knows its ground altitude (20 m)")
    p.add_argument("--force", action="store_true",
                   help="upload even if a vehicle's home does not match the plan's or is "
                        "unknown")
    p.add_argument("--heartbeat-timeout", type=float, default=5.0, metavar="S",
                   help="wait this long for each vehicle's heartbeat (5 s)")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress, no summary")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    return p


# ------------------------------------------------------------------------ reading

def _mission_of(uav_id: int, path: str) -> PlannedMission:
    from .inspect import command_name, read_mission_file

    mf = read_mission_file(path)
    unsaved = [c for c in mf.complex_items if c["generated_items"] is None]
    if unsaved:
        c = unsaved[0]
        raise InputError(path, f"mission item {c['index']} is a QGroundControl "
                               f"'{c['complexItemType']}' whose waypoints are not saved in the "
                               f"file: it cannot be uploaded without QGroundControl")
    if not mf.items:
        raise InputError(path, "no mission items to upload")
    if mf.home is None:
        raise InputError(path, "no home in the file (plannedHomePosition): the vehicle's "
                               "home cannot be checked against it")
    for it in mf.items:
        if not all(math.isfinite(v) or math.isnan(v) for v in (it.param1, it.param2,
                                                               it.param3, it.param4, it.z_m)):
            raise InputError(path, f"item {it.seq} ({command_name(it.command)}): a "
                                   f"parameter is infinite")
    vehicle_type = (mf.info or {}).get("vehicleType")
    kind = "fixed-wing" if vehicle_type == mav.MAV_TYPE_FIXED_WING else "multirotor"
    frames = {it.frame for it in mf.items if it.command <= 95}
    alt_frame = ("amsl" if frames & {mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT} else
                 "terrain" if frames & {mav.MAV_FRAME_GLOBAL_TERRAIN_ALT,
                                        mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT} else "relative")
    lat, lon, alt = mf.home
    known = bool(mf.home_alt_known and math.isfinite(alt))
    mission = Mission(uav_id=uav_id, items=list(mf.items), home_lat_deg=lat, home_lon_deg=lon,
                      home_amsl_m=alt if known else 0.0, vehicle_kind=kind,
                      cruise_speed_m_s=float((mf.info or {}).get("cruiseSpeed") or 0.0),
                      hover_speed_m_s=float((mf.info or {}).get("hoverSpeed") or 0.0),
                      alt_frame=alt_frame, home_amsl_known=known)
    return PlannedMission(uav_id, path, mission, (lat, lon, alt if known else math.nan), known)


def _report_of(directory: Path) -> dict:
    report = directory / "report.json"
    name = str(directory)
    if not report.is_file():
        raise InputError(name, "not a plan directory: no report.json (give a plan directory "
                               "written by plan-survey, or a .plan/.waypoints file)")
    try:
        if report.stat().st_size > _MAX_REPORT_BYTES:
            raise InputError(str(report), "too large to be a plan-survey report")
        doc = json.loads(report.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(str(report), f"cannot read: {getattr(exc, 'strerror', None) or exc}"
                         ) from None
    except (ValueError, RecursionError):
        raise InputError(str(report), "not valid JSON") from None
    if not (isinstance(doc, dict) and "plan_survey_version" in doc
            and isinstance(doc.get("uavs"), list)):
        raise InputError(str(report), "not a plan-survey report (no plan_survey_version "
                                      "and uavs)")
    return doc


def read_plan(path) -> list[PlannedMission]:
    """The missions of a plan directory (in report.json's UAV order) or of one file;
    InputError (exit 2) if missing, unreadable or not a plan."""
    p = Path(path)
    name = str(path)
    if not p.exists():
        raise InputError(name, "no such file or directory")
    if p.is_file():
        return [_mission_of(1, name)]
    if not p.is_dir():
        raise InputError(name, "neither a plan directory nor a mission file")
    doc = _report_of(p)
    out = []
    for k, u in enumerate(doc["uavs"]):
        files = u.get("files") if isinstance(u, dict) else None
        uav_id = u.get("id") if isinstance(u, dict) else None
        if not (isinstance(files, list) and isinstance(uav_id, int)
                and all(isinstance(f, str) and "/" not in f for f in files)):
            raise InputError(str(p / "report.json"), f"uavs[{k}]: no id and files")
        chosen = ([f for f in files if f.endswith(".plan")]
                  or [f for f in files if f.endswith(".waypoints")])
        if not chosen:
            raise InputError(str(p / "report.json"), f"uav-{uav_id} lists no .plan or "
                                                     f".waypoints file")
        out.append(_mission_of(uav_id, str(p / chosen[0])))
    if not out:
        raise InputError(str(p / "report.json"), "the plan has no UAVs")
    return out


# ------------------------------------------------------------------------ checks

def check_capacity(planned: Sequence[PlannedMission], flavour: Optional[str],
                   capacity: Optional[int]) -> None:
    """Each mission fits the autopilot's storage, or InputError naming the file: refused,
    never truncated. Without a flavour or a capacity, the vehicle decides (NO_SPACE)."""
    if flavour is None and capacity is None:
        return
    for pm in planned:
        fl = flavour or "px4"
        n = mav.wire_item_count(len(pm.mission.items), flavour or "px4")
        limit = capacity if capacity is not None else mav.mission_capacity(
            fl, pm.mission.vehicle_kind)
        if n > limit:
            if capacity is not None:
                whose, hint = f"--mission-capacity {limit}", ""
            else:
                whose = f"the {fl} mission capacity of {limit} items (docs/upload.md)"
                hint = ", or give --mission-capacity N if this autopilot stores more"
            raise InputError(pm.path, f"{n} mission items on the vehicle exceed {whose}: "
                                      f"refused, not truncated; plan fewer items per UAV "
                                      f"(more --uavs){hint}")


def horizontal_distance_m(a: tuple[float, float], b: tuple[float, float]) -> float:
    """Distance (m) on the WGS84 ellipsoid between (lat, lon) points."""
    from pyproj import Geod
    _, _, d = Geod(ellps="WGS84").inv(a[1], a[0], b[1], b[0])
    return float(d)


def _fmt_home(h) -> str:
    alt = "altitude unknown" if h is None or not math.isfinite(h[2]) else f"{h[2]:.1f} m AMSL"
    return f"({h[0]:.7f}, {h[1]:.7f}, {alt})"


def home_problem(plan_home, plan_alt_known: bool, vehicle_home, tolerance_m: float,
                 alt_tolerance_m: float) -> tuple[Optional[str], Optional[float]]:
    """(why the homes do not match or None, horizontal distance m or None)."""
    if vehicle_home is None:
        return ("the vehicle reports no home position (HOME_POSITION not received after "
                "MAV_CMD_REQUEST_MESSAGE; no GPS fix?), so it cannot be checked against the "
                f"plan's home {_fmt_home(plan_home)}"), None
    d = horizontal_distance_m(plan_home[:2], vehicle_home[:2])
    if d > tolerance_m:
        return (f"the vehicle's home {_fmt_home(vehicle_home)} is {d:.1f} m from the plan's "
                f"home {_fmt_home(plan_home)} (--home-tolerance-m {tolerance_m:g})"), d
    if plan_alt_known and math.isfinite(vehicle_home[2]):
        dz = vehicle_home[2] - plan_home[2]
        if abs(dz) > alt_tolerance_m:
            return (f"the vehicle's home {_fmt_home(vehicle_home)} is {dz:+.1f} m in altitude "
                    f"from the plan's home {_fmt_home(plan_home)} ({d:.1f} m apart "
                    f"horizontally; --home-alt-tolerance-m {alt_tolerance_m:g})"), d
    return None, d


# ------------------------------------------------------------------------ the command

def _finite_flag(value: float, flag: str, *, positive: bool = False) -> float:
    if not math.isfinite(value) or value < 0 or (positive and value == 0):
        raise InputError(flag, f"must be a finite number {'>' if positive else '≥'} 0, "
                               f"got {value}")
    return value


def _urls(text: str) -> list[str]:
    urls = [u.strip() for u in text.split(",")]
    if not all(urls):
        raise InputError("--to", f"empty URL in '{text}'")
    return urls


def _link_timeout(text: Optional[str]) -> Optional[float]:
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        raise InputError("--link-timeout", f"expected seconds, got {text!r}") from None
    return _finite_flag(value, "--link-timeout", positive=True)


def upload_plan(args, progress=None) -> list[dict]:
    """Steps 1–4 of the module docstring for parsed arguments; one result dict per UAV.
    InputError (exit 2) before any link; LinkError (exit 4) for the vehicles."""
    from ..mavlink.link import connect, parse_url, upload_on_links
    from ..progress import announce, track

    urls = _urls(args.to)
    for u in urls:
        try:
            parse_url(u, "--to")
        except LinkError as exc:
            raise InputError("--to", str(exc).removeprefix("--to: ")) from None
    link_timeout_s = _link_timeout(args.link_timeout)
    tol = _finite_flag(args.home_tolerance_m, "--home-tolerance-m")
    alt_tol = _finite_flag(args.home_alt_tolerance_m, "--home-alt-tolerance-m")
    hb_timeout = _finite_flag(args.heartbeat_timeout, "--heartbeat-timeout", positive=True)
    if args.mission_capacity is not None and args.mission_capacity < 1:
        raise InputError("--mission-capacity", f"must be at least 1, got "
                                               f"{args.mission_capacity}")
    key = None
    if args.signing_key is not None:
        from .signing_key import read_signing_key, shared_key_warning
        key, shared = read_signing_key(args.signing_key)
        if shared:
            sys.stderr.write(shared_key_warning(args.signing_key) + "\n")
    planned = read_plan(args.plan)
    if len(urls) != len(planned):
        raise InputError("--to", f"{len(urls)} URL(s) for {len(planned)} mission(s) in "
                                 f"{args.plan}: give one URL per UAV")
    check_capacity(planned, args.flavour, args.mission_capacity)
    # every input checked (a bad one is one line, exit 2): progress only from here
    announce(progress, f"plan read: {len(planned)} mission(s), "
                       f"{sum(len(p.mission.items) for p in planned)} items")

    links = []
    try:
        with track(progress, f"connecting to {len(urls)} vehicle(s)", total=len(urls)) as st:
            for pm, url in zip(planned, urls):
                name = f"uav-{pm.uav_id} ({url})"
                link = connect(url, signing_key=key, timeout_s=hb_timeout, name=name,
                               link_timeout_s=link_timeout_s)
                links.append(link)
                if args.flavour is not None and link.flavour != args.flavour:
                    what = (link.flavour if link.flavour in _FLAVOURS
                            else "neither px4 nor ardupilot")
                    raise LinkError(name, f"the vehicle is {what} (heartbeat autopilot "
                                          f"{link.autopilot}), --flavour says "
                                          f"{args.flavour}; nothing uploaded")
                st.advance()
        homes, problems = [], []
        with track(progress, "checking home positions", total=len(links)) as st:
            for pm, link in zip(planned, links):
                vh = link.home_position()
                why, d = home_problem(pm.home, pm.home_alt_known, vh, tol, alt_tol)
                homes.append((vh, d))
                if why is not None:
                    problems.append((link.name, why))
                st.advance()
        if problems and not args.force:
            first, why = problems[0]
            also = "".join(f"; also {n}: {w}" for n, w in problems[1:])
            raise LinkError(first, f"{why}{also}; nothing uploaded to any vehicle (--force "
                                   f"to upload anyway)")
        for n, why in problems:   # --force: said, not hidden
            sys.stderr.write(f"plan-survey upload: warning: {n}: {why}; uploading anyway "
                             f"(--force)\n")
        missions = []
        for pm, link, (vh, _) in zip(planned, links, homes):
            m = pm.mission
            if vh is not None and link.flavour == "ardupilot":
                # ArduPilot's seq 0 is home: send the one it flies from, never move it
                from dataclasses import replace
                m = replace(m, home_lat_deg=vh[0], home_lon_deg=vh[1], home_amsl_m=vh[2])
            missions.append(m)
        results = upload_on_links(links, missions, progress=progress)
    finally:
        for link in links:
            link.close()
    out = []
    for pm, res, (vh, d) in zip(planned, results, homes):
        out.append({"uav": pm.uav_id, "file": pm.path, "url": res.url, "flavour": res.flavour,
                    "sysid": res.sysid, "items_on_vehicle": res.items_sent,
                    "acknowledged": res.ack, "verified_by_download": res.verified,
                    "vehicle_home": None if vh is None else
                    {"lat_deg": vh[0], "lon_deg": vh[1], "alt_amsl_m": vh[2]},
                    "home_distance_m": None if d is None else round(d, 2),
                    "elapsed_s": round(res.elapsed_s, 3)})
    return out


def run_upload(argv: Sequence[str]) -> int:
    """The ``upload`` subcommand; returns the exit code (2 bad input, 4 link/vehicle)."""
    argv = list(argv)
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    from ..progress import cli_progress, close_cli_progress
    try:
        results = upload_plan(args, progress=cli_progress(args))
    except PlanSurveyError as exc:
        from ..progress import close_all
        close_all()
        if args.debug:
            raise
        sys.stderr.write(f"plan-survey upload: {exc}\n")
        return exc.exit_code
    close_cli_progress(args)
    if args.json:
        print(json.dumps(results, indent=2))
    elif not args.quiet:
        for r in results:
            home = ("" if r["home_distance_m"] is None else
                    f"; vehicle home {r['home_distance_m']:.1f} m from the plan's")
            print(f"uav-{r['uav']} → {r['url']}: {r['items_on_vehicle']} items acknowledged "
                  f"({r['acknowledged']}) and verified by download ({r['flavour']}, sysid "
                  f"{r['sysid']}){home}")
    return 0
