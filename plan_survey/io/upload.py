"""Reading written plans back for ``plan-survey upload`` (the subcommand: :mod:`.upload_cli`).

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

Why the default horizontal bound is the plan's corridor half-width (δ, 2 m unless the plan
says otherwise, from ``report.json``'s ``path_safety.corridor_half_width_m``): the path
certificate judged the take-off and return from the planned home; the vehicle takes off from
and returns to its own. A home within the corridor is inside what was certified; farther, the
take-off and return legs were not checked, so the upload is refused unless the crew says
otherwise: ``--home-tolerance-m M`` (GNSS puts a home within a few metres, tens with a poor
fix at boot; near obstacles re-plan with the vehicle's real home instead) or ``--force``.
The check also catches the wrong site, the wrong plan or a stale home. 20 m in altitude:
SRTM-class DEMs state about 16 m absolute vertical accuracy (90 %), and GNSS altitude adds a
few metres.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

from ..errors import InputError
from ..mavlink import enums as mav
from ..mission.types import Mission

#: without a report.json: δ's default, the corridor half-width of a multirotor plan
DEFAULT_HOME_TOLERANCE_M = 2.0
DEFAULT_HOME_ALT_TOLERANCE_M = 20.0
#: report.json of a plan directory read at most this large (ours are a few kB)
_MAX_REPORT_BYTES = 64 * 2**20
FLAVOURS = ("px4", "ardupilot")


@dataclass
class PlannedMission:
    """One UAV's mission as read from its file."""

    uav_id: int
    path: str
    mission: Mission
    #: (lat, lon, alt AMSL or NaN) of the plan's home, and whether the altitude is known
    home: tuple[float, float, float]
    home_alt_known: bool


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


def certified_home_tolerance_m(path) -> float:
    """How far (m) a vehicle's home may lie from the plan's and stay within what the path
    certificate judged: the corridor half-width in a plan directory's report.json, else
    :data:`DEFAULT_HOME_TOLERANCE_M`."""
    p = Path(path)
    if p.is_dir():
        safety = _report_of(p).get("path_safety") or {}
        w = safety.get("corridor_half_width_m") if isinstance(safety, dict) else None
        if isinstance(w, (int, float)) and math.isfinite(w) and w > 0:
            return float(w)
    return DEFAULT_HOME_TOLERANCE_M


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

