"""QGC WPL 110 plain-text missions (MAVLink file-format page).

Line 1 is ``QGC WPL 110``; then one tab-separated item per line:
INDEX CURRENT FRAME COMMAND P1 P2 P3 P4 LAT LON ALT AUTOCONTINUE. By the convention of
QGroundControl and Mission Planner, index 0 is the home position; the mission's items follow
from index 1.

Line 0 is written as a NAV_WAYPOINT above home at the take-off altitude, in the mission's
own altitude frame (not the ground AMSL in frame GLOBAL). QGroundControl and Mission Planner
take only its latitude/longitude as the planned home; ArduPilot overwrites seq 0 with its
own home; and a loader that sends every line (MAVProxy's ``wp load``) to PX4, which treats
seq 0 as a plain waypoint, gets a harmless waypoint over home at the first survey altitude
instead of a dive to 0 m AMSL (docs/mavlink.md, "Home and altitude frames").
"""
from __future__ import annotations

from pathlib import Path

from ..mavlink import enums as mav
from ..mission.types import Mission, MissionItem

HEADER = "QGC WPL 110"


def _fmt(value: float) -> str:
    return repr(float(value))  # shortest round-trip repr; 'nan' for NaN


def wpl_text(mission: Mission) -> str:
    lines = [HEADER]
    home = [0, 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_CMD_NAV_WAYPOINT, 0.0, 0.0, 0.0,
            0.0, mission.home_lat_deg, mission.home_lon_deg, 0.0, 1]
    takeoff = next((it for it in mission.items if it.command == mav.MAV_CMD_NAV_TAKEOFF), None)
    if takeoff is not None:  # the take-off point: above home, in the mission's frame
        home[2], home[10] = takeoff.frame, takeoff.z_m
    rows = [home] + [[it.seq + 1, it.current, it.frame, it.command, it.param1, it.param2,
                      it.param3, it.param4, it.lat_deg, it.lon_deg, it.z_m, it.autocontinue]
                     for it in mission.items]
    for r in rows:
        lines.append("\t".join([str(int(v)) for v in r[:4]] + [_fmt(v) for v in r[4:11]]
                               + [str(int(r[11]))]))
    return "\n".join(lines) + "\n"


def write_wpl(mission: Mission, path: Path) -> None:
    Path(path).write_text(wpl_text(mission))


def parse_wpl(text: str) -> tuple[MissionItem, list[MissionItem]]:
    """(home item, mission items re-numbered from 0). Raises ValueError naming the line."""
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if not lines or not lines[0].startswith("QGC WPL"):
        raise ValueError("line 1: not a QGC WPL file (expected 'QGC WPL 110')")
    if lines[0].split()[-1] != "110":
        raise ValueError(f"line 1: unsupported version {lines[0].split()[-1]!r} (expected 110)")
    items = []
    for n, ln in enumerate(lines[1:], start=2):
        f = ln.split("\t") if "\t" in ln else ln.split()
        if len(f) != 12:
            raise ValueError(f"line {n}: {len(f)} fields, expected 12")
        try:
            idx, cur, frame, cmd = (int(f[0]), int(f[1]), int(f[2]), int(f[3]))
            p = [float(v) for v in f[4:11]]
            auto = int(f[11])
        except ValueError as exc:
            raise ValueError(f"line {n}: {exc}") from None
        if idx != len(items):
            raise ValueError(f"line {n}: index {idx}, expected {len(items)}")
        items.append(MissionItem(seq=idx, frame=frame, command=cmd, param1=p[0], param2=p[1],
                                 param3=p[2], param4=p[3], lat_deg=p[4], lon_deg=p[5], z_m=p[6],
                                 current=cur, autocontinue=auto))
    if not items:
        raise ValueError("no items (not even the home line)")
    home, rest = items[0], items[1:]
    return home, [MissionItem(**{**it.__dict__, "seq": k}) for k, it in enumerate(rest)]
