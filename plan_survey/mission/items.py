"""Items stage: a UAV's Tour becomes MAVLink mission items in WGS84.

Layout of every mission (seq from 0; an ArduPilot uploader adds its home item itself):
  NAV_TAKEOFF above home (to the tour's first altitude),
  DO_CHANGE_SPEED wherever a tour waypoint sets a new speed (MAV_FRAME_MISSION, which both
  PX4 and ArduPilot accept for DO_ commands),
  one NAV_WAYPOINT per tour waypoint (param2 = acceptance radius, param4 = NaN: keep yaw),
  NAV_RETURN_TO_LAUNCH.
A fixed wing's tour with a climb-out top (``Tour.take_off_top_m``) has its NAV_TAKEOFF placed at
that top (PX4 climbs towards it; ArduPilot climbs on the heading it is launched on, which the
plan states) and ends with NAV_LAND at the launch point instead of the return: the landing glide
retraces the climb-out line from the tour's last waypoint.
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
                  uav_id: int = 1, alt_frame: str = "relative") -> Mission:
    """MAVLink items for one UAV's tour (see the module docstring for the layout)."""
    wps = list(tour.waypoints)
    top = tour.take_off_top_m if isinstance(vehicle, FixedWing) else None
    hx, hy = terrain.home_xy_m
    # the waypoints, the take-off point (home, or a fixed wing's climb-out top), home on the
    # ground (a fixed wing's landing point)
    take_off = ((hx, hy, wps[0].alt_m if wps else limits.min_alt_m) if top is None
                else (float(top[0]), float(top[1]), float(top[2])))
    xs = np.array([w.x_m for w in wps] + [take_off[0], hx], float)
    ys = np.array([w.y_m for w in wps] + [take_off[1], hy], float)
    agl = np.array([w.alt_m for w in wps] + [take_off[2], 0.0])
    z, frame = mission_altitude_m(xs, ys, agl, terrain, alt_frame)
    lon, lat = terrain.frame.to_wgs84(xs, ys)
    home_lon, home_lat = (float(lon[-1]), float(lat[-1]))

    items: list[MissionItem] = []

    def add(**kw) -> None:
        items.append(MissionItem(seq=len(items), **kw))

    takeoff_param1 = FIXED_WING_TAKEOFF_PITCH_DEG if isinstance(vehicle, FixedWing) else 0.0
    add(frame=frame, command=mav.MAV_CMD_NAV_TAKEOFF, param1=takeoff_param1,
        param4=math.nan, lat_deg=float(lat[-2]), lon_deg=float(lon[-2]), z_m=float(z[-2]))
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
    if top is not None:
        add(frame=frame, command=mav.MAV_CMD_NAV_LAND, param4=math.nan, lat_deg=home_lat,
            lon_deg=home_lon, z_m=float(z[-1]))
    else:
        add(frame=mav.MAV_FRAME_MISSION, command=mav.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    return Mission(
        uav_id=uav_id, items=items, home_lat_deg=home_lat, home_lon_deg=home_lon,
        home_amsl_m=terrain.home_ground_amsl_m, vehicle_kind=vehicle.kind,
        cruise_speed_m_s=vehicle.cruise_speed_m_s,
        hover_speed_m_s=getattr(vehicle, "v_hor_m_s", vehicle.cruise_speed_m_s),
        alt_frame=alt_frame,
        # a GeoJSON loaded without --dem leaves the ground at the 0.0 default: unknown
        home_amsl_known=terrain.elevation is not None or terrain.ground_amsl_m != 0.0,
    )


def launch_heading_deg(mission) -> Optional[float]:
    """A fixed wing's launch heading (deg true, clockwise from north): from home towards its
    NAV_TAKEOFF item's position, when that lies away from home (the climb-out line, which
    the landing glide retraces); None otherwise."""
    from pyproj import Geod

    for it in mission.items:
        if it.command == mav.MAV_CMD_NAV_TAKEOFF:
            az, _, dist = Geod(ellps="WGS84").inv(mission.home_lon_deg, mission.home_lat_deg,
                                                   it.lon_deg, it.lat_deg)
            return round(float(az) % 360.0, 1) if dist > 1.0 else None
    return None


def build_missions(tours: Sequence[Tour], terrain: Terrain, vehicle: Vehicle, limits: Limits,
                   *, alt_frame: str = "relative") -> list[Mission]:
    """One mission per tour, UAV ids from 1."""
    return [build_mission(t, terrain, vehicle, limits, uav_id=k + 1, alt_frame=alt_frame)
            for k, t in enumerate(tours)]
