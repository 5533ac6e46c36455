"""QGroundControl ``.plan`` (JSON) writer for plain SimpleItem missions (the reader of the
format is :func:`.inspect.read_plan_document`).

Format: QGC dev guide, "Plan File Format". NaN params (e.g. "keep yaw") are JSON null, as QGC
writes them. ``AltitudeMode``: 1 relative to home, 2 AMSL, 3 above terrain.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Sequence

from ..mavlink import enums as mav
from ..mission.types import Mission

_ALTITUDE_MODE = {"relative": 1, "amsl": 2, "terrain": 3}
_FRAME_ALT_FRAME = {mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: "relative",
                    mav.MAV_FRAME_GLOBAL_RELATIVE_ALT: "relative",
                    mav.MAV_FRAME_GLOBAL_INT: "amsl", mav.MAV_FRAME_GLOBAL: "amsl",
                    mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: "terrain"}
_VEHICLE_TYPE = {"multirotor": mav.MAV_TYPE_QUADROTOR, "fixed-wing": mav.MAV_TYPE_FIXED_WING}


def _json_float(value: float) -> Any:
    return None if math.isnan(value) else value


def plan_document(mission: Mission, *, fence_polygons: Sequence[Sequence[tuple[float, float]]] = (),
                  firmware_type: int = mav.MAV_AUTOPILOT_PX4) -> dict:
    """The .plan JSON object. ``fence_polygons`` are exclusion zones as [(lat, lon), …]."""
    items = []
    for it in mission.items:
        item: dict[str, Any] = {
            "type": "SimpleItem",
            "autoContinue": bool(it.autocontinue),
            "command": it.command,
            "doJumpId": it.seq + 1,
            "frame": it.frame,
            "params": [_json_float(p) for p in (it.param1, it.param2, it.param3, it.param4,
                                                 it.lat_deg, it.lon_deg, it.z_m)],
        }
        if it.frame in _FRAME_ALT_FRAME:
            item["Altitude"] = it.z_m
            item["AltitudeMode"] = _ALTITUDE_MODE[_FRAME_ALT_FRAME[it.frame]]
            item["AMSLAltAboveTerrain"] = None
        items.append(item)
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "plan-survey",
        "mission": {
            "version": 2,
            "firmwareType": firmware_type,
            "vehicleType": _VEHICLE_TYPE.get(mission.vehicle_kind, mav.MAV_TYPE_QUADROTOR),
            "cruiseSpeed": mission.cruise_speed_m_s,
            "hoverSpeed": mission.hover_speed_m_s,
            "globalPlanAltitudeMode": _ALTITUDE_MODE.get(mission.alt_frame, 1),
            # QGC needs a number here; it is the ground AMSL only where a DEM (or the
            # Terrain) gives it, else 0 as a placeholder, flagged below. QGC uses it for
            # display; it uploads no home to PX4 and ArduPilot replaces seq 0 with its own
            "plannedHomePosition": [mission.home_lat_deg, mission.home_lon_deg,
                                    mission.home_amsl_m if mission.home_amsl_known else 0.0],
            "items": items,
        },
        "geoFence": {
            "version": 2,
            "circles": [],
            "polygons": [{"polygon": [[lat, lon] for lat, lon in poly], "inclusion": False,
                          "version": 1} for poly in fence_polygons],
        },
        "rallyPoints": {"version": 2, "points": []},
        # ignored by QGroundControl (unknown keys are not read)
        "planSurvey": {"homeAltitudeKnown": bool(mission.home_amsl_known)},
    }


def write_plan(mission: Mission, path: Path, **kwargs) -> None:
    Path(path).write_text(json.dumps(plan_document(mission, **kwargs), indent=2) + "\n")
