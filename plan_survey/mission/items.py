"""Items stage: a UAV's Tour becomes MAVLink mission items in WGS84.

Layout of every mission (seq from 0; an ArduPilot uploader adds its home item itself):
  NAV_TAKEOFF above home (to the tour's first altitude),
  DO_CHANGE_SPEED wherever a tour waypoint sets a new speed (MAV_FRAME_MISSION, which both
  PX4 and ArduPilot accept for DO_ commands),
  one NAV_WAYPOINT per tour waypoint (param2 = acceptance radius, param4 = NaN: keep yaw),
  NAV_RETURN_TO_LAUNCH.
Position frame: GLOBAL_RELATIVE_ALT_INT (altitude above home) unless another is asked for.
"""
from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

from ..models import FixedWing, Limits, Vehicle
from ..terrain.altitude import FRAMES, mission_altitude_m
from ..terrain.model import Terrain
from ..mavlink import enums as mav
from .types import Mission, MissionItem, Tour

#: NAV_TAKEOFF param1 for fixed wings: minimum pitch (deg) during the climb
FIXED_WING_TAKEOFF_PITCH_DEG = 15.0

#: mission altitude reference name -> MAVLink frame of the position items
ALT_FRAMES = FRAMES


def build_mission(tour: Tour, terrain: Terrain, vehicle: Vehicle, limits: Limits, *,
                  uav_id: int = 1, alt_frame: str = "relative",
                  sortie: Optional[int] = None) -> Mission:
    """MAVLink items for one UAV's tour (see the module docstring for the layout)."""
    wps = list(tour.waypoints)
    xs = np.array([w.x_m for w in wps] + [terrain.home_xy_m[0]], float)
    ys = np.array([w.y_m for w in wps] + [terrain.home_xy_m[1]], float)
    agl = np.array([w.alt_m for w in wps] + [wps[0].alt_m if wps else limits.min_alt_m])
    z, frame = mission_altitude_m(xs, ys, agl, terrain, alt_frame)
    lon, lat = terrain.frame.to_wgs84(xs, ys)
    home_lon, home_lat = (float(lon[-1]), float(lat[-1]))

    items: list[MissionItem] = []

    def add(**kw) -> None:
        items.append(MissionItem(seq=len(items), **kw))

    takeoff_param1 = FIXED_WING_TAKEOFF_PITCH_DEG if isinstance(vehicle, FixedWing) else 0.0
    add(frame=frame, command=mav.MAV_CMD_NAV_TAKEOFF, param1=takeoff_param1,
        param4=math.nan, lat_deg=home_lat, lon_deg=home_lon, z_m=float(z[-1]))
    speed_type = (mav.SPEED_TYPE_AIRSPEED if isinstance(vehicle, FixedWing)
                  else mav.SPEED_TYPE_GROUNDSPEED)
    current_speed = None
    for k, w in enumerate(wps):
        if w.speed_m_s is not None and w.speed_m_s != current_speed:
            add(frame=mav.MAV_FRAME_MISSION, command=mav.MAV_CMD_DO_CHANGE_SPEED,
                param1=float(speed_type), param2=float(w.speed_m_s), param3=-1.0)
            current_speed = w.speed_m_s
        radius = limits.delta_m if w.acceptance_radius_m is None else w.acceptance_radius_m
        add(frame=frame, command=mav.MAV_CMD_NAV_WAYPOINT, param2=float(radius),
            param4=math.nan, lat_deg=float(lat[k]), lon_deg=float(lon[k]), z_m=float(z[k]))
    add(frame=mav.MAV_FRAME_MISSION, command=mav.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    return Mission(
        uav_id=uav_id, items=items, home_lat_deg=home_lat, home_lon_deg=home_lon,
        home_amsl_m=terrain.home_ground_amsl_m, vehicle_kind=vehicle.kind,
        cruise_speed_m_s=vehicle.cruise_speed_m_s,
        hover_speed_m_s=getattr(vehicle, "v_hor_m_s", vehicle.cruise_speed_m_s),
        alt_frame=alt_frame,
        # a GeoJSON loaded without --dem leaves the ground at the 0.0 default: unknown
        home_amsl_known=terrain.elevation is not None or terrain.ground_amsl_m != 0.0,
        sortie=sortie,
    )


def build_missions(tours: Sequence[Tour], terrain: Terrain, vehicle: Vehicle, limits: Limits,
                   *, alt_frame: str = "relative", sorties: Sequence = ()) -> list[Mission]:
    """One mission per tour, UAV ids from 1; with ``sorties`` (types.Sortie, one per tour)
    the UAV and sortie numbers come from them (no sortie number for a UAV's only flight)."""
    if not sorties:
        return [build_mission(t, terrain, vehicle, limits, uav_id=k + 1, alt_frame=alt_frame)
                for k, t in enumerate(tours)]
    count: dict[int, int] = {}
    for s in sorties:
        count[s.uav] = count.get(s.uav, 0) + 1
    return [build_mission(tours[s.tour], terrain, vehicle, limits, uav_id=s.uav,
                          alt_frame=alt_frame, sortie=s.index if count[s.uav] > 1 else None)
            for s in sorties]
