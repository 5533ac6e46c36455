"""Items stage: a UAV's Tour becomes MAVLink mission items in WGS84.

Layout of every mission (seq from 0; an ArduPilot uploader adds its home item itself):
  NAV_TAKEOFF above home (to the tour's first altitude),
  DO_CHANGE_SPEED wherever a tour waypoint sets a new speed (MAV_FRAME_MISSION, which both
  PX4 and ArduPilot accept for DO_ commands),
  the gimbal pointed straight down before the first waypoint (unless ``capture="none"``):
  PX4 DO_GIMBAL_MANAGER_PITCHYAW (pitch -90°, yaw 0 relative to the vehicle, follow mode),
  ArduPilot DO_MOUNT_CONTROL (pitch -90°, roll 0, yaw 0, MAV_MOUNT_MODE_MAVLINK_TARGETING),
  one NAV_WAYPOINT per tour waypoint (param2 = acceptance radius, param4 = NaN: keep yaw;
  with rectangle footprints (``yaw_deg``) a vantage waypoint's param4 is its footprint yaw),
  the camera items right after a vantage waypoint (the first waypoint of each vantage point
  in this tour; shaping points take no picture): ``capture="photo"`` one
  IMAGE_START_CAPTURE single shot (param3 = 1 image, param4 = capture sequence number from
  1); ``capture="video"`` VIDEO_START_CAPTURE after the first and VIDEO_STOP_CAPTURE after
  the last,
  NAV_RETURN_TO_LAUNCH.
A fixed wing's tour with a climb-out top (``Tour.take_off_top_m``) has its NAV_TAKEOFF placed at
that top (PX4 climbs towards it; ArduPilot climbs on the heading it is launched on, which the
plan states) and ends with NAV_LAND at the launch point instead of the return: the landing glide
retraces the climb-out line from the tour's last waypoint.
Position frame: GLOBAL_RELATIVE_ALT_INT (altitude above home) unless another is asked for.
"""
from __future__ import annotations

import dataclasses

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

CAPTURE_MODES = ("photo", "video", "none")
FLAVOURS = ("px4", "ardupilot")
#: gimbal pitch for a nadir camera (MAVLink: positive up)
NADIR_PITCH_DEG = -90.0


def vantage_waypoint_indices(tour: Tour) -> list[int]:
    """Indices of the tour waypoints at which a picture is taken: the first waypoint of each
    vantage point (a tour may pass a vantage point again, e.g. after a detour)."""
    seen: set[int] = set()
    out = []
    for k, w in enumerate(tour.waypoints):
        if w.vantage_index is not None and w.vantage_index not in seen:
            seen.add(w.vantage_index)
            out.append(k)
    return out


def build_mission(tour: Tour, terrain: Terrain, vehicle: Vehicle, limits: Limits, *,
                  uav_id: int = 1, alt_frame: str = "relative", capture: str = "photo",
                  flavour: str = "px4", yaw_deg: Optional[np.ndarray] = None,
                  sortie: Optional[int] = None) -> Mission:
    """MAVLink items for one UAV's tour (see the module docstring for the layout)."""
    if capture not in CAPTURE_MODES:
        raise ValueError(f"capture {capture!r} is not one of {CAPTURE_MODES}")
    if flavour not in FLAVOURS:
        raise ValueError(f"flavour {flavour!r} is not one of {FLAVOURS}")
    wps = list(tour.waypoints)
    shots = vantage_waypoint_indices(tour) if capture != "none" else []
    first_shot, last_shot = (shots[0], shots[-1]) if shots else (None, None)
    shots_at = set(shots)
    top = tour.take_off_top_m if isinstance(vehicle, FixedWing) else None
    if tour.launch_xy_m is not None:   # a sortie from another launch point: its home
        terrain = dataclasses.replace(terrain, home_xy_m=tuple(tour.launch_xy_m))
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
    if shots:
        if flavour == "ardupilot":
            add(frame=mav.MAV_FRAME_MISSION, command=mav.MAV_CMD_DO_MOUNT_CONTROL,
                param1=NADIR_PITCH_DEG, z_m=float(mav.MAV_MOUNT_MODE_MAVLINK_TARGETING))
        else:
            add(frame=mav.MAV_FRAME_MISSION, command=mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
                param1=NADIR_PITCH_DEG, param2=0.0, param3=math.nan, param4=math.nan)
    current_speed = None
    photo_seq = 0
    for k, w in enumerate(wps):
        if w.speed_m_s is not None and w.speed_m_s != current_speed:
            add(frame=mav.MAV_FRAME_MISSION, command=mav.MAV_CMD_DO_CHANGE_SPEED,
                param1=float(speed_type), param2=float(w.speed_m_s), param3=-1.0)
            current_speed = w.speed_m_s
        radius = limits.delta_m if w.acceptance_radius_m is None else w.acceptance_radius_m
        yaw = (math.nan if yaw_deg is None or w.vantage_index is None
               else float(yaw_deg[w.vantage_index]) % 360.0)
        add(frame=frame, command=mav.MAV_CMD_NAV_WAYPOINT, param2=float(radius),
            param4=yaw, lat_deg=float(lat[k]), lon_deg=float(lon[k]), z_m=float(z[k]))
        if k in shots_at and capture == "photo":
            photo_seq += 1
            add(frame=mav.MAV_FRAME_MISSION, command=mav.MAV_CMD_IMAGE_START_CAPTURE,
                param1=0.0, param2=0.0, param3=1.0, param4=float(photo_seq))
        if capture == "video" and k == first_shot:
            add(frame=mav.MAV_FRAME_MISSION, command=mav.MAV_CMD_VIDEO_START_CAPTURE)
        if capture == "video" and k == last_shot:
            add(frame=mav.MAV_FRAME_MISSION, command=mav.MAV_CMD_VIDEO_STOP_CAPTURE)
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
        alt_frame=alt_frame, flavour=flavour,
        # a GeoJSON loaded without --dem leaves the ground at the 0.0 default: unknown
        home_amsl_known=terrain.elevation is not None or terrain.ground_amsl_m != 0.0,
        sortie=sortie,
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
                   *, alt_frame: str = "relative", capture: str = "photo",
                   flavour: str = "px4", yaw_deg: Optional[np.ndarray] = None,
                   sorties: Sequence = ()) -> list[Mission]:
    """One mission per tour, UAV ids from 1; ``yaw_deg`` (per vantage point) for rectangle
    footprints; with ``sorties`` (types.Sortie, one per tour) the UAV and sortie numbers come
    from them (no sortie number for a UAV's only flight)."""
    kw = dict(alt_frame=alt_frame, capture=capture, flavour=flavour, yaw_deg=yaw_deg)
    if not sorties:
        return [build_mission(t, terrain, vehicle, limits, uav_id=k + 1, **kw)
                for k, t in enumerate(tours)]
    count: dict[int, int] = {}
    for s in sorties:
        count[s.uav] = count.get(s.uav, 0) + 1
    return [build_mission(tours[s.tour], terrain, vehicle, limits, uav_id=s.uav,
                          sortie=s.index if count[s.uav] > 1 else None, **kw)
            for s in sorties]


def capture_points(mission: Mission) -> list[MissionItem]:
    """The NAV_WAYPOINT after which each IMAGE_START_CAPTURE of ``mission`` is taken."""
    out, last = [], None
    for it in mission.items:
        if it.command == mav.MAV_CMD_NAV_WAYPOINT:
            last = it
        elif it.command == mav.MAV_CMD_IMAGE_START_CAPTURE and last is not None:
            out.append(last)
    return out


def capture_summary(missions: Sequence[Mission]) -> dict:
    """What the missions' camera items do: the mode, the number of photos (per UAV and in
    all) and whether video is recorded."""
    per = [len(capture_points(m)) for m in missions]
    video = any(it.command == mav.MAV_CMD_VIDEO_START_CAPTURE for m in missions
                for it in m.items)
    mode = "photo" if sum(per) else ("video" if video else "none")
    return {"mode": mode, "photo_count": int(sum(per)), "photos_per_uav": per}
