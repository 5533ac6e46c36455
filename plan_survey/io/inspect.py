"""``plan-survey inspect FILE…``: read, validate and summarise mission files from anyone.

Reads QGroundControl ``.plan`` (JSON) and QGC WPL 110 ``.waypoints`` files, whatever wrote
them (the format is sniffed from the content, not the suffix). A malformed file is one clear
line naming the file and the problem, exit code 2: not JSON, not a Plan, a missing key, a
wrong WPL header or field count, lat/lon out of range. QGroundControl ComplexItems are
reported, not rejected: a ``survey`` or ``CorridorScan`` carries the SimpleItems QGC
generated for it (``TransectStyleComplexItem.Items``), which are counted and measured with the
rest; a ``StructureScan`` (or an unknown kind) has no saved items and is listed as such.

The summary: items by command, NAV_WAYPOINT count, path length over the positioned items
(straight legs, horizontal, on the WGS84 ellipsoid, from home and back if the mission ends in
RETURN_TO_LAUNCH), altitude range per frame, and home.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

from ..errors import InputError, PlanSurveyError
from ..mavlink import enums as mav
from ..mission.types import MissionItem

#: ComplexItem kinds whose generated SimpleItems are saved in the file
TRANSECT_STYLE = ("survey", "CorridorScan")
MAV_CMD_NAV_LAST = 95  # MAV_CMD_NAV_* are 16…95 in common.xml
#: frames whose x/y are latitude/longitude
GLOBAL_FRAMES = {0, 3, 5, 6, 10, 11}
#: NAV commands whose lat/lon 0, 0 means "here" (the current position), not a place
POSITION_OPTIONAL = {mav.MAV_CMD_NAV_TAKEOFF, mav.MAV_CMD_NAV_LAND, 17, 18, 19, 31, 84, 85}
ALT_REFERENCE = {0: "AMSL", 5: "AMSL", 3: "relative to home", 6: "relative to home",
                 10: "above terrain", 11: "above terrain"}


def _dialect():
    from pymavlink.dialects.v20 import ardupilotmega  # superset of common.xml
    return ardupilotmega


def command_name(cmd: int) -> str:
    entry = _dialect().enums["MAV_CMD"].get(int(cmd))
    return entry.name.removeprefix("MAV_CMD_") if entry is not None else f"command {cmd}"


def frame_name(frame: int) -> str:
    entry = _dialect().enums["MAV_FRAME"].get(int(frame))
    return entry.name.removeprefix("MAV_FRAME_") if entry is not None else f"frame {frame}"


@dataclass
class MissionFile:
    """A mission file as read: items (ComplexItems expanded where the file saves them),
    home (lat, lon, alt AMSL) or None, and what was found beyond plain SimpleItems."""

    path: str
    kind: str
    items: list[MissionItem]
    home: Optional[tuple[float, float, float]]
    complex_items: list[dict] = field(default_factory=list)
    info: dict = field(default_factory=dict)
    #: whether ``home``'s altitude is a real ground altitude AMSL: False for plan-survey's
    #: 0 m placeholder (``planSurvey.homeAltitudeKnown``) and a WPL line 0 not in an AMSL
    #: frame; for other writers' .plan files, whether the altitude is finite and non-zero
    home_alt_known: bool = False


# ------------------------------------------------------------------------- reading

def _number(value, where: str, path: str) -> float:
    if value is None:
        return math.nan  # QGC writes NaN params as null
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(path, f"{where}: {value!r} is not a number")
    return float(value)


def _simple_item(item: dict, seq: int, where: str, path: str) -> MissionItem:
    for key in ("command", "params", "frame"):
        if key not in item:
            raise InputError(path, f"{where}: missing key '{key}'")
    params = item["params"]
    if not isinstance(params, list) or len(params) != 7:
        n = len(params) if isinstance(params, list) else type(params).__name__
        raise InputError(path, f"{where}: 'params' must be a list of 7 numbers, got {n}")
    p = [_number(v, f"{where} params[{k}]", path) for k, v in enumerate(params)]
    cmd = _number(item["command"], f"{where} command", path)
    frame = _number(item["frame"], f"{where} frame", path)
    if not (cmd.is_integer() and frame.is_integer()):
        raise InputError(path, f"{where}: command and frame must be integers")
    return MissionItem(seq=seq, frame=int(frame), command=int(cmd), param1=p[0], param2=p[1],
                       param3=p[2], param4=p[3], lat_deg=p[4], lon_deg=p[5], z_m=p[6],
                       autocontinue=int(bool(item.get("autoContinue", True))))


def _read_plan(path: str, text: str) -> MissionFile:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(path, f"not valid JSON: {exc.msg} (line {exc.lineno}, "
                               f"column {exc.colno})") from None
    return read_plan_document(doc, path)


def read_plan_document(doc, path: str = "<plan>") -> MissionFile:
    """A parsed QGroundControl ``.plan`` document (the one reader of the format): its items
    (SimpleItems, and the saved items of transect-style ComplexItems), home and info;
    InputError naming ``path`` for anything malformed."""
    if not isinstance(doc, dict):
        raise InputError(path, f"not a QGroundControl plan: the top level is a "
                               f"{type(doc).__name__}, not an object")
    if doc.get("fileType") != "Plan":
        raise InputError(path, f"not a QGroundControl plan: fileType is "
                               f"{doc.get('fileType')!r} (expected 'Plan')")
    mission = doc.get("mission")
    if not isinstance(mission, dict):
        raise InputError(path, "missing key 'mission'" if mission is None
                         else "'mission' is not an object")
    items_in = mission.get("items")
    if not isinstance(items_in, list):
        raise InputError(path, "missing key 'mission.items'" if items_in is None
                         else "'mission.items' is not a list")
    items: list[MissionItem] = []
    complex_items = []
    for k, item in enumerate(items_in):
        where = f"mission item {k}"
        if not isinstance(item, dict):
            raise InputError(path, f"{where}: not an object")
        kind = item.get("type")
        if kind == "SimpleItem":
            items.append(_simple_item(item, len(items), where, path))
        elif kind == "ComplexItem":
            ctype = item.get("complexItemType", "?")
            saved = (item.get("TransectStyleComplexItem") or {}).get("Items")
            entry = {"index": k, "complexItemType": ctype, "generated_items": None}
            if ctype in TRANSECT_STYLE and isinstance(saved, list):
                for j, sub in enumerate(saved):
                    if not isinstance(sub, dict) or sub.get("type", "SimpleItem") != "SimpleItem":
                        raise InputError(path, f"{where} ({ctype}) item {j}: not a SimpleItem")
                    items.append(_simple_item(sub, len(items), f"{where} ({ctype}) item {j}",
                                              path))
                entry["generated_items"] = len(saved)
            complex_items.append(entry)
        else:
            raise InputError(path, f"{where}: unknown type {kind!r} "
                                   f"(expected 'SimpleItem' or 'ComplexItem')")
    home = mission.get("plannedHomePosition")
    home_t = None
    if home is not None:
        if not (isinstance(home, list) and len(home) >= 2):
            raise InputError(path, "mission.plannedHomePosition must be [lat, lon, alt]")
        vals = [_number(v, "plannedHomePosition", path) for v in home[:3]]
        home_t = (vals[0], vals[1], vals[2] if len(vals) > 2 else math.nan)
    info = {"groundStation": doc.get("groundStation"),
            "firmwareType": mission.get("firmwareType"),
            "vehicleType": mission.get("vehicleType"),
            "cruiseSpeed": mission.get("cruiseSpeed"), "hoverSpeed": mission.get("hoverSpeed"),
            "geofence_polygons": len((doc.get("geoFence") or {}).get("polygons") or []),
            "geofence_circles": len((doc.get("geoFence") or {}).get("circles") or []),
            "rally_points": len((doc.get("rallyPoints") or {}).get("points") or [])}
    ours = doc.get("planSurvey")
    if isinstance(ours, dict) and "homeAltitudeKnown" in ours:
        alt_known = ours.get("homeAltitudeKnown") is True
    else:
        alt_known = home_t is not None and math.isfinite(home_t[2]) and home_t[2] != 0.0
    return MissionFile(path=path, kind="QGroundControl plan", items=items, home=home_t,
                       complex_items=complex_items, info=info,
                       home_alt_known=bool(alt_known and home_t is not None))


def _read_wpl(path: str, text: str) -> MissionFile:
    from .wpl import parse_wpl

    try:
        home, items = parse_wpl(text)
    except ValueError as exc:
        raise InputError(path, str(exc)) from None
    # line 0's altitude is a ground altitude only in an AMSL frame (plan-survey writes the
    # take-off point there, relative to home)
    alt = home.z_m if home.frame in (0, 5) else math.nan
    return MissionFile(path=path, kind="QGC WPL 110", items=items,
                       home=(home.lat_deg, home.lon_deg, alt),
                       home_alt_known=math.isfinite(alt))


def read_mission_file(path: str | Path) -> MissionFile:
    """Read and validate a .plan or .waypoints file; InputError (one line) if malformed."""
    name = str(path)
    p = Path(path)
    if not p.is_file():
        raise InputError(name, "no such file" if not p.exists() else "not a file")
    try:
        text = p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(name, f"not a text file ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise InputError(name, f"cannot read: {exc.strerror}") from None
    head = text.lstrip()
    if not head:
        raise InputError(name, "empty file")
    if head.startswith("QGC WPL") or (p.suffix.lower() in (".waypoints", ".txt")
                                      and not head.startswith("{")):
        mf = _read_wpl(name, text)
    elif head.startswith("{") or head.startswith("[") or p.suffix.lower() == ".plan":
        mf = _read_plan(name, text)
    else:
        raise InputError(name, "neither a QGroundControl .plan (JSON) nor a QGC WPL file "
                               "(first line should be 'QGC WPL 110')")
    validate_positions(mf)
    return mf


def has_position(item: MissionItem) -> bool:
    """A NAV item in a global frame with a place (lat/lon 0, 0 on take-off/land = here)."""
    if item.command > MAV_CMD_NAV_LAST or item.frame not in GLOBAL_FRAMES:
        return False
    if item.command == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        return False
    if item.command in POSITION_OPTIONAL and item.lat_deg == 0.0 and item.lon_deg == 0.0:
        return False
    if item.command in POSITION_OPTIONAL and math.isnan(item.lat_deg):
        return False
    return True


def validate_positions(mf: MissionFile) -> None:
    """Every positioned item and the home have finite lat in [-90, 90], lon in [-180, 180]."""
    def check(lat, lon, where):
        if not (math.isfinite(lat) and -90.0 <= lat <= 90.0):
            raise InputError(mf.path, f"{where}: latitude {lat} is out of range [-90, 90]")
        if not (math.isfinite(lon) and -180.0 <= lon <= 180.0):
            raise InputError(mf.path, f"{where}: longitude {lon} is out of range [-180, 180]")

    if mf.home is not None:
        check(mf.home[0], mf.home[1], "home")
    for it in mf.items:
        if it.command <= MAV_CMD_NAV_LAST and it.frame in GLOBAL_FRAMES and \
                it.command != mav.MAV_CMD_NAV_RETURN_TO_LAUNCH and has_position(it):
            check(it.lat_deg, it.lon_deg, f"item {it.seq} ({command_name(it.command)})")


# ------------------------------------------------------------------------ summary

def mission_stats(mf: MissionFile) -> dict:
    """Counts, path length and altitude ranges of a mission file (plain data)."""
    from pyproj import Geod

    by_cmd = Counter(command_name(it.command) for it in mf.items)
    positioned = [it for it in mf.items if has_position(it)]
    lats = [it.lat_deg for it in positioned]
    lons = [it.lon_deg for it in positioned]
    ends_rtl = bool(mf.items) and mf.items[-1].command == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH
    if mf.home is not None and positioned:
        lats = [mf.home[0]] + lats + ([mf.home[0]] if ends_rtl else [])
        lons = [mf.home[1]] + lons + ([mf.home[1]] if ends_rtl else [])
    length = 0.0
    if len(lats) >= 2:
        length = float(Geod(ellps="WGS84").line_length(lons, lats))
    alts: dict[str, dict] = {}
    for it in positioned:
        if not math.isfinite(it.z_m):
            continue
        key = frame_name(it.frame)
        a = alts.setdefault(key, {"frame": it.frame, "min_m": it.z_m, "max_m": it.z_m,
                                  "reference": ALT_REFERENCE.get(it.frame, "frame-defined")})
        a["min_m"] = min(a["min_m"], it.z_m)
        a["max_m"] = max(a["max_m"], it.z_m)
    triggers, last = [], None
    for it in mf.items:
        if has_position(it) and it.command <= MAV_CMD_NAV_LAST:
            last = it
        elif it.command == mav.MAV_CMD_IMAGE_START_CAPTURE and last is not None:
            triggers.append([last.lat_deg, last.lon_deg])
    return {
        "file": mf.path, "kind": mf.kind, "item_count": len(mf.items),
        # IMAGE_START_CAPTURE items and the position each is taken at (the last positioned
        # item before it); gimbal: a DO_MOUNT_CONTROL or DO_GIMBAL_MANAGER_PITCHYAW is there
        "photo_count": by_cmd.get("IMAGE_START_CAPTURE", 0),
        "trigger_points": triggers,
        "gimbal_command": any(it.command in mav.GIMBAL_COMMANDS for it in mf.items),
        "items_by_command": dict(by_cmd),
        "waypoint_count": by_cmd.get("NAV_WAYPOINT", 0),
        "positioned_item_count": len(positioned),
        "path_length_m": round(length, 3),
        "path_from_home": mf.home is not None and bool(positioned),
        "returns_to_launch": ends_rtl,
        "altitude_m": alts,
        "home": (None if mf.home is None else
                 {"lat_deg": mf.home[0], "lon_deg": mf.home[1], "alt_amsl_m": mf.home[2]}),
        "complex_items": mf.complex_items,
        **({"plan": mf.info} if mf.info else {}),
    }


def inspect_summary(stats: dict) -> str:
    from .summary import table

    lines = [f"{stats['file']}: {stats['kind']}, {stats['item_count']} mission items, "
             f"{stats['waypoint_count']} NAV_WAYPOINT"]
    h = stats["home"]
    if h is not None:
        alt = "" if not math.isfinite(h["alt_amsl_m"]) else f", {h['alt_amsl_m']:.1f} m AMSL"
        lines.append(f"  home          {h['lat_deg']:.7f}, {h['lon_deg']:.7f}{alt}")
    else:
        lines.append("  home          not in the file")
    how = "straight legs, horizontal"
    if stats["path_from_home"]:
        how += ", from home" + (" and back (RTL)" if stats["returns_to_launch"] else "")
    lines.append(f"  path length   {stats['path_length_m']:,.1f} m over "
                 f"{stats['positioned_item_count']} positioned items ({how})")
    if stats["photo_count"] or stats["gimbal_command"]:
        lines.append(f"  photos        {stats['photo_count']} IMAGE_START_CAPTURE at "
                     f"{len(stats['trigger_points'])} trigger points; gimbal command: "
                     + ("yes" if stats["gimbal_command"] else "no"))
    for name, a in stats["altitude_m"].items():
        lines.append(f"  altitude      {a['min_m']:.1f}–{a['max_m']:.1f} m {a['reference']} "
                     f"(frame {a['frame']} {name})")
    for c in stats["complex_items"]:
        if c["generated_items"] is None:
            lines.append(f"  ComplexItem   item {c['index']} is a '{c['complexItemType']}': its "
                         "waypoints are generated by QGroundControl and not saved in the file "
                         "(not counted above)")
        else:
            lines.append(f"  ComplexItem   item {c['index']} is a '{c['complexItemType']}' with "
                         f"{c['generated_items']} saved items (counted above)")
    plan = stats.get("plan") or {}
    if plan.get("geofence_polygons") or plan.get("geofence_circles") or plan.get("rally_points"):
        lines.append(f"  geofence      {plan['geofence_polygons']} polygon(s), "
                     f"{plan['geofence_circles']} circle(s); {plan['rally_points']} rally point(s)")
    rows = sorted(stats["items_by_command"].items(), key=lambda kv: (-kv[1], kv[0]))
    lines += table(["command", "items"], [[k, str(v)] for k, v in rows], right=(1,))
    return "\n".join(lines)


def run_inspect(argv: Sequence[str]) -> int:
    """The ``inspect`` subcommand; returns the exit code (2 for a malformed file)."""
    p = argparse.ArgumentParser(prog="plan-survey inspect",
                                description="Validate and summarise .plan / .waypoints files.")
    p.add_argument("files", nargs="+", metavar="FILE")
    p.add_argument("--json", action="store_true", help="print the summaries as JSON")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    try:
        args = p.parse_args(list(argv))
    except SystemExit as exc:
        return int(exc.code or 0)
    out, code = [], 0
    for f in args.files:
        try:
            stats = mission_stats(read_mission_file(f))
        except PlanSurveyError as exc:
            if args.debug:
                raise
            sys.stderr.write(f"plan-survey inspect: {exc}\n")
            code = max(code, exc.exit_code)
            continue
        out.append(stats)
        if not args.json:
            print(inspect_summary(stats))
    if args.json and out:
        print(json.dumps(out if len(args.files) > 1 else out[0], indent=2))
    return code
