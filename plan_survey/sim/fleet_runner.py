"""Fly a plan end to end: simulated vehicles, real UDP loopback, our mission client.

:func:`simulate_plan` starts one :class:`SimVehicle` per mission (system ids 1..m, each on a
free UDP port), uploads every mission concurrently with
:func:`plan_survey.mavlink.link.upload_missions` (ACK + verified download), starts
them over MAVLink, flies until every vehicle has landed and disarmed, and returns the flown
tracks in the terrain's local frame.

Starting rules:

* default (one tour per UAV: partition, one UAV per area): the UAVs share one launch
  point, so they are launched one after another, UAV k at k × :func:`launch_interval_s`
  (the largest climb to a take-off altitude plus the time to fly 20 m), as a crew
  launching from one spot does; launched together they climbed out on top of each other
  and, with tours that begin alike, stayed within 2 m. ``start_offsets_s[k]`` (simulated
  seconds) replaces that schedule if given — e.g. zeros, or offsets for identical,
  un-rotated missions.
* shared loop (``fleet.mode == "shared-loop"``, see mission/fleet.py): the missions are
  already rotated, so the offsets are NOT applied as delays. Deployment as the fleet stage
  specifies: in ``deploy_rank`` order, UAV k is started, flies to its start point (the
  NAV_WAYPOINT of tour waypoint ``loop_slot.hold_at_waypoint_index``, else the top of its
  NAV_TAKEOFF)
  and is switched to hold there (the simulated clock is frozen at the instant the item is
  reached, so the switch has no simulated latency); when all hold, the clock is frozen
  again and every UAV is switched back to its mission mode: a synchronised start.

Separation rule (``min_separation_m``): the minimum 3-D distance between two UAVs over the
simulated instants at which both are in their survey phase — from the synchronised start
(shared loop) or from reaching their first NAV_WAYPOINT (otherwise) to reaching their last
NAV_WAYPOINT. Take-off, deployment transits, the return to launch and landing, all near
home where UAVs share a launch point, are excluded; ``min_separation_airborne_m`` reports
the minimum over every instant at which both are more than 1 m above ground, for honesty.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Optional, Sequence

import numpy as np

from ..errors import LinkError
from ..mavlink.link import MavlinkLink, connect, upload_missions
from ..mavlink.defs import AMSL_FRAMES, ARDUPILOT, M, PX4
from ..mission.types import LoopSlot
from ..progress import track
from .frames import ScalarFrame
from .vehicle import SimVehicle
from .world import SimWorld


@dataclass
class FlownTrack:
    """One UAV's flown track: ``t_s`` (n,) simulated seconds since the simulator started,
    ``xyz_m`` (n, 3) local frame x, y (m) and z AMSL (m), ``alt_agl_m`` (n,).

    ``reached`` lists (item_index, t_s, x_m, y_m, z_amsl_m) for every mission item the
    vehicle reported reached (item_index in the Mission's numbering, without home).
    """

    uav_id: int
    t_s: np.ndarray
    xyz_m: np.ndarray
    alt_agl_m: np.ndarray
    reached: list
    start_t_s: Optional[float]
    landed_t_s: Optional[float]
    survey_window_s: tuple
    #: simulated instants at which the UAV was below the ground (a plan into the terrain)
    terrain_contacts: int = 0
    #: the photos its camera took (sim/camera.py Capture records)
    captures: list = field(default_factory=list)
    #: [start_t_s, stop_t_s] of each video recording
    videos: list = field(default_factory=list)
    #: lowest battery fraction in flight (1.0 with an unlimited endurance), and the
    #: simulated second of the low-battery RTL failsafe (None: not triggered)
    battery_min_fraction: float = 1.0
    battery_failsafe_t_s: Optional[float] = None


@dataclass
class WaypointCheck:
    uav_id: int
    item_index: int
    target_m: tuple          # local x, y, z AMSL
    acceptance_m: float
    min_distance_m: float

    @property
    def reached(self) -> bool:
        # param2 travels as a float32: allow its rounding (relative 1e-6) on top
        return self.min_distance_m <= self.acceptance_m * (1 + 1e-6) + 1e-6


@dataclass
class FlownResult:
    """What the simulated flight measured (see the module docstring for the rules)."""

    tracks: list
    mission_time_s: float
    per_uav_time_s: list
    min_separation_m: float
    min_separation_airborne_m: float
    min_separation_rule: str
    waypoints: list
    flavour: str
    speedup: float
    achieved_speedup: float
    wall_time_s: float
    uploads: list = field(default_factory=list)
    sync_start_t_s: Optional[float] = None
    #: per UAV, the distinct CAMERA_IMAGE_CAPTURED messages our ground station received
    images_received: list = field(default_factory=list)

    @property
    def all_waypoints_reached(self) -> bool:
        return all(w.reached for w in self.waypoints)

    def to_report(self) -> dict:
        """JSON-ready summary for report.json (None where a value does not exist, e.g. the
        separation of a single UAV)."""
        def num(x):
            return None if x is None or not math.isfinite(x) else round(float(x), 3)

        return {
            "flavour": self.flavour,
            "flown_mission_time_s": num(self.mission_time_s),
            "per_uav_time_s": [num(t) for t in self.per_uav_time_s],
            # simulated second of each UAV's start (staggered launches from one launch
            # point, see simulate_plan); flown_mission_time_s runs from the first
            "start_t_s": [num(tr.start_t_s) for tr in self.tracks],
            "min_separation_m": num(self.min_separation_m),
            "min_separation_airborne_m": num(self.min_separation_airborne_m),
            "min_separation_rule": self.min_separation_rule,
            "terrain_contacts": sum(t.terrain_contacts for t in self.tracks),
            "waypoints_reached": sum(w.reached for w in self.waypoints),
            "waypoints_total": len(self.waypoints),
            "photos_taken": sum(len(t.captures) for t in self.tracks),
            "camera_image_captured_received": sum(self.images_received),
            "speedup": self.speedup,
            "achieved_speedup": round(self.achieved_speedup, 1),
            "wall_time_s": round(self.wall_time_s, 2),
        }


SEPARATION_RULE = ("3-D distance between UAV pairs while both are in the survey phase "
                   "(from the synchronised start, or from the first NAV_WAYPOINT reached, "
                   "to the last NAV_WAYPOINT reached); take-off, transits to the loop, "
                   "return and landing near home excluded")


def _nav_indices(mission) -> list[int]:
    return [k for k, it in enumerate(mission.items) if it.command == M.MAV_CMD_NAV_WAYPOINT]


def _hold_index(mission, slot: Optional[LoopSlot]) -> Optional[int]:
    """Mission item after which a shared-loop UAV waits for the synchronised start."""
    items = mission.items
    navs = _nav_indices(mission)
    # mission/fleet.py: the tour waypoint to hold at (tour waypoint j is the mission's j-th
    # NAV_WAYPOINT); None: the UAV whose start point is home holds at the top of its climb
    idx = None if slot is None else slot.hold_at_waypoint_index
    if idx is not None:
        return navs[int(idx)] if 0 <= int(idx) < len(navs) else None
    for k, it in enumerate(items):
        if it.command == M.MAV_CMD_NAV_TAKEOFF:
            return k
    navs = _nav_indices(mission)
    return navs[0] if navs else None


def launch_interval_s(mission, vehicle) -> float:
    """Simulated seconds between launches from one shared launch point: the climb to the
    mission's take-off altitude (rest to rest at v_ver, a_ver for a multirotor; at v_ver for
    a fixed wing, which climbs out straight ahead) plus the time to fly 20 m clear of it. A
    fixed wing whose climb-out ends away from the launch point (its tours start and end on
    top of that climb) also flies until its waypoints are 3ρ + 20 m from that top, so the
    next one climbing out on the same line meets none of its turns there."""
    takeoff = [it for it in mission.items if it.command == M.MAV_CMD_NAV_TAKEOFF]
    z = float(takeoff[0].z_m) if takeoff else 0.0
    if takeoff and takeoff[0].frame in AMSL_FRAMES:
        z -= float(mission.home_amsl_m)          # --alt-frame amsl: height above home
    z = max(z, 0.0)
    v_ver = float(getattr(vehicle, "v_ver_m_s", 1.0))
    a_ver = float(getattr(vehicle, "a_ver_m_s2", 0.0) or 0.0)
    climb = z / v_ver + (v_ver / a_ver if a_ver > 0 else 0.0)
    clear_m = 20.0
    if getattr(vehicle, "kind", "") == "fixed-wing":
        top = _local_m(takeoff[0], mission) if takeoff else np.zeros(2)
        if float(np.hypot(*top)) > 1.0:
            clear_m += _path_until_away_m(mission, top, 3.0 * vehicle.min_turn_radius_m + 20.0)
        else:
            climb = min(climb, 10.0)   # it is 10 s × its speed away along the climb-out by then
    return round(climb + clear_m / float(vehicle.cruise_speed_m_s), 1)


def _local_m(item, mission) -> np.ndarray:
    """(east, north) m of a mission item from the mission's home (equirectangular: the
    distances here are a few km at most)."""
    lat0 = math.radians(mission.home_lat_deg)
    return np.array([math.radians(item.lon_deg - mission.home_lon_deg) * math.cos(lat0),
                     math.radians(item.lat_deg - mission.home_lat_deg)]) * 6_371_000.0


def _path_until_away_m(mission, top_m: np.ndarray, radius_m: float) -> float:
    """Length (m) of the waypoint polyline from ``top_m`` to its first waypoint farther than
    ``radius_m`` from it."""
    pos, length = top_m, 0.0
    for it in mission.items:
        if it.command != M.MAV_CMD_NAV_WAYPOINT:
            continue
        q = _local_m(it, mission)
        length += float(np.hypot(*(q - pos)))
        pos = q
        if float(np.hypot(*(q - top_m))) > radius_m:
            break
    return length


def _estimate_time_s(mission, vehicle, frame) -> float:
    pts = [frame.to_local(it.lon_deg, it.lat_deg) + (it.z_m,)
           for it in mission.items if it.command == M.MAV_CMD_NAV_WAYPOINT]
    if not pts:
        return 60.0
    p = np.array(pts, float)
    length = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) + 2 * float(
        np.linalg.norm(p[0, :2] - p[-1, :2]))
    v = vehicle.cruise_speed_m_s
    climb = float(np.max(np.abs(p[:, 2]))) / getattr(vehicle, "v_ver_m_s", 1.0)
    return length / v + 2 * climb + 5.0 * len(pts) * (v / getattr(vehicle, "a_hor_m_s2", v))


def _polyline_distance_m(xyz: np.ndarray, p: np.ndarray) -> float:
    """Least distance (m) from p to the track as flown: the simulator integrates with a
    constant velocity over each step, so the path between two samples is their segment."""
    if len(xyz) == 0:
        return math.inf
    if len(xyz) == 1:
        return float(np.linalg.norm(xyz[0] - p))
    a, ab = xyz[:-1], np.diff(xyz, axis=0)
    den = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.where(den > 0, den, 1.0), 0.0, 1.0)
    return float(np.min(np.linalg.norm(a + t[:, None] * ab - p, axis=1)))


def simulate_plan(missions: Sequence, terrain, vehicle, *, flavour: str = PX4,
                  speedup: float = 50.0, start_offsets_s: Optional[Sequence[float]] = None,
                  progress=None, fleet=None, dt_s: float = 0.05,
                  max_sim_time_s: Optional[float] = None, signing_key: Optional[bytes] = None,
                  wall_timeout_s: Optional[float] = None,
                  link_timeout_s: Optional[float] = None, camera=None) -> FlownResult:
    """Fly ``missions`` (types.Mission, one per UAV) in the simulator; see module docstring.

    ``vehicle`` is the models.Multirotor/FixedWing flown by every UAV; ``terrain`` gives the
    local frame (tracks come out in ``terrain.frame``) and the ground. Raises LinkError if a
    vehicle cannot be reached, rejects its mission, or does not finish within
    ``max_sim_time_s`` simulated seconds (default: generous, from the mission length).
    ``link_timeout_s`` overrides the deadline of each mission transfer (``--link-timeout``).
    ``camera`` (a models.Camera) is what each vehicle's MAVLink camera describes itself as.
    """
    m = len(missions)
    if m == 0:
        raise ValueError("no missions to simulate")
    wall0 = time.monotonic()
    frame = ScalarFrame(terrain.frame)
    ground = None if terrain.is_flat else (lambda x, y: float(terrain.ground_amsl(x, y)))
    shared = fleet is not None and getattr(fleet, "mode", "") == "shared-loop"
    slots = [t.loop_slot for t in fleet.tours] if fleet is not None else [None] * m
    offsets = [0.0] * m
    if start_offsets_s is None and not shared and m > 1:
        gap = max(launch_interval_s(mis, vehicle) for mis in missions)
        offsets = [k * gap for k in range(m)]
    elif start_offsets_s is not None and not shared:
        offsets = [float(o) for o in start_offsets_s]
        if len(offsets) != m:
            raise ValueError(f"{len(offsets)} start offsets for {m} missions")
    est = max(_estimate_time_s(mis, vehicle, frame) for mis in missions)
    if max_sim_time_s is None:
        max_sim_time_s = 3.0 * est * (2 if shared else 1) + max(offsets) + 600.0
    if wall_timeout_s is None:
        wall_timeout_s = max_sim_time_s / speedup * 3.0 + 60.0

    world = SimWorld(speedup=speedup, dt_s=dt_s)
    sims: list[SimVehicle] = []
    for k, mis in enumerate(missions):
        v = SimVehicle(k + 1, vehicle, flavour=flavour, home_lat_deg=mis.home_lat_deg,
                       home_lon_deg=mis.home_lon_deg, home_amsl_m=mis.home_amsl_m,
                       frame=frame, ground_amsl=ground, signing_key=signing_key,
                       camera=camera)
        world.add_vehicle(v)
        sims.append(v)
    first = 1 if flavour == ARDUPILOT else 0   # vehicle seq of Mission item 0
    links: list[MavlinkLink] = []
    world.pause_at(0.0)   # the clock stays frozen while we connect and upload
    world.start()
    try:
        urls = [world.url(k) for k in range(m)]
        uploads = upload_missions(urls, list(missions), progress=progress,
                                  signing_key=signing_key, link_timeout_s=link_timeout_s)
        for k in range(m):
            links.append(connect(urls[k], signing_key=signing_key,
                                 name=f"uav-{missions[k].uav_id} ({urls[k]})",
                                 link_timeout_s=link_timeout_s))
        sync_t = None
        started = [False] * m
        t_deploy = world.sim_t
        if shared:
            order = sorted(range(m), key=lambda k: k if slots[k] is None
                           else slots[k].deploy_rank)
            for k in order:
                hold = _hold_index(missions[k], slots[k])
                if hold is None:
                    continue
                # the clock is frozen here (at 0, or at the previous UAV's breakpoint)
                sims[k].break_on_reach = hold + first
                links[k].start()
                started[k] = True
                world.resume()
                _wait_break(world, sims[k], links, wall0 + wall_timeout_s,
                            t_deploy + max_sim_time_s)
                links[k].set_mode("LOITER")
                sims[k].break_on_reach = None
                sims[k].break_hit = False
                world.pause_at(world.sim_t)   # stays frozen until the next start
                world.wait_paused(5.0)
            # synchronised start: freeze the clock, release everyone, run again
            world.pause_at(world.sim_t)
            world.wait_paused(5.0)
            sync_t = world.sim_t
            for k in range(m):
                if started[k]:
                    links[k].set_mode("AUTO" if flavour == ARDUPILOT else "MISSION")
                else:
                    links[k].start()
                    started[k] = True
            world.resume()
        else:
            # the clock is frozen while a group of UAVs is started, so that UAVs with the
            # same offset start at the same simulated instant whatever the speed-up
            world.pause_at(world.sim_t)
            world.wait_paused(5.0)
            t0 = world.sim_t
            for off in sorted(set(offsets)):
                if world.sim_t < t0 + off - 1e-9:
                    world.pause_at(t0 + off)
                    _wait_until_paused(world, links, wall0 + wall_timeout_s)
                for k in range(m):
                    if offsets[k] == off:
                        links[k].start()
                        started[k] = True
                world.resume()
        _fly_until_landed(world, sims, links, world.sim_t + max_sim_time_s,
                          wall0 + wall_timeout_s, progress)
        _pump_all(links, 0.1, world)     # the last messages in flight
        images = [len({m.image_index for m in ln.telemetry.images}) for ln in links]
    finally:
        for ln in links:
            ln.close()
        world.stop()
    result = _analyse(missions, sims, terrain, frame, flavour, speedup, world, uploads, sync_t,
                      time.monotonic() - wall0)
    result.images_received = images
    return result


def _pump_all(links, seconds: float, world: Optional[SimWorld] = None) -> None:
    for ln in links:
        ln.pump(seconds / max(len(links), 1))
    if world is not None and world.error is not None:
        raise RuntimeError(f"simulator stopped: {world.error!r}") from world.error


def _wait_until_paused(world: SimWorld, links, wall_deadline: float) -> None:
    while not world.wait_paused(0.0):
        _pump_all(links, 0.02, world)
        if time.monotonic() > wall_deadline:
            raise LinkError("simulator", "timed out waiting for the simulated clock")


def _wait_break(world: SimWorld, sim: SimVehicle, links, wall_deadline: float,
                max_sim_time_s: float) -> None:
    while not (sim.break_hit and world.wait_paused(0.0)):
        _pump_all(links, 0.02, world)
        if time.monotonic() > wall_deadline or world.sim_t > max_sim_time_s:
            raise LinkError(f"uav-{sim.sysid}", "did not reach its start point for the "
                                                "synchronised start in time")


def _fly_until_landed(world, sims, links, max_sim_time_s, wall_deadline, progress) -> None:
    """Watch every vehicle over MAVLink until it is on the ground and disarmed."""
    done = [False] * len(sims)
    rtl_sent = [False] * len(sims)
    with track(progress, "simulated flight (s)", total=max_sim_time_s) as step:
        last_t = world.sim_t
        while not all(done):
            _pump_all(links, 0.05, world)
            for k, ln in enumerate(links):
                if done[k]:
                    continue
                tel = ln.telemetry
                mc = tel.mission_current
                on_ground = tel.landed_state == M.MAV_LANDED_STATE_ON_GROUND
                if mc is not None and getattr(mc, "mission_state", 0) == 5 and not on_ground \
                        and not rtl_sent[k] and sims[k].landed_t is None:
                    ln.rtl()   # mission ended in the air (no RTL/LAND item): bring it home
                    rtl_sent[k] = True
                if sims[k].landed_t is not None and not sims[k].armed:
                    # landed and disarmed, from the vehicle's own state: at a large speed-up
                    # the simulated clock can run past the time limit before that telemetry
                    # (capped in wall time) reaches us
                    done[k] = True
            step.advance(world.sim_t - last_t)
            last_t = world.sim_t
            if all(done):
                world.pause_at(world.sim_t)   # nothing left to fly: stop the clock
                break
            if world.sim_t > max_sim_time_s:
                late = [f"uav-{k + 1}" for k in range(len(sims)) if not done[k]]
                raise LinkError(", ".join(late), f"mission not completed by simulated time "
                                                 f"{max_sim_time_s:.0f} s")
            if time.monotonic() > wall_deadline:
                raise LinkError("simulator", "wall-clock timeout while flying the missions")


def _analyse(missions, sims, terrain, frame, flavour, speedup, world, uploads, sync_t,
             wall_s) -> FlownResult:
    first = 1 if flavour == ARDUPILOT else 0
    tracks, checks, per_uav = [], [], []
    n = min(len(v.track) for v in sims)
    landed = [v.landed_t for v in sims if v.landed_t is not None]
    if landed and len(landed) == len(sims) and n:
        # drop the idle tail on the ground after the last landing (+ 5 s)
        t_end = max(landed) + 5.0
        n = min(n, 1 + sum(1 for row in sims[0].track[:n] if row[0] <= t_end))
    for mis, v in zip(missions, sims):
        arr = np.array(v.track[:n], float).reshape(-1, 4)
        xyz = arr[:, 1:4]
        g = terrain.ground_amsl(xyz[:, 0], xyz[:, 1]) if len(xyz) else np.zeros(0)
        reached = [(seq - first, t, x, y, z) for (seq, t, x, y, z) in v.reached]
        navs = set(_nav_indices(mis))
        nav_t = [r[1] for r in reached if r[0] in navs]
        t_begin = sync_t if sync_t is not None else (min(nav_t) if nav_t else math.inf)
        window = (t_begin, max(nav_t) if nav_t else -math.inf)
        tracks.append(FlownTrack(mis.uav_id, arr[:, 0], xyz, xyz[:, 2] - g, reached,
                                 v.start_t, v.landed_t, window, len(v.terrain_contacts),
                                 captures=list(v.camera.captures),
                                 videos=[list(iv) for iv in v.camera.videos],
                                 battery_min_fraction=v.battery_min_fraction,
                                 battery_failsafe_t_s=v.battery_failsafe_t))
        per_uav.append(math.nan if v.landed_t is None or v.start_t is None
                       else v.landed_t - v.start_t)
        for k in sorted(navs):
            it = mis.items[k]
            # the vehicle flies to the int32 degE7 position it was sent (≈1 cm rounding)
            x, y = frame.to_local(round(it.lon_deg * 1e7) / 1e7, round(it.lat_deg * 1e7) / 1e7)
            if it.frame in (M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL):
                z = it.z_m
            elif it.frame in (M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT):
                z = float(terrain.ground_amsl(x, y)) + it.z_m
            else:
                z = mis.home_amsl_m + it.z_m
            acc = it.param2 if it.param2 > 0 else v.default_acceptance_m
            d = _polyline_distance_m(xyz, np.array([x, y, z]))
            checks.append(WaypointCheck(mis.uav_id, k, (x, y, z), float(acc), d))
    sep, sep_air = math.inf, math.inf
    if len(tracks) > 1:
        t = tracks[0].t_s
        for a in range(len(tracks)):
            for b in range(a + 1, len(tracks)):
                ta, tb = tracks[a], tracks[b]
                d = np.linalg.norm(ta.xyz_m - tb.xyz_m, axis=1)
                both = ((t >= ta.survey_window_s[0]) & (t <= ta.survey_window_s[1])
                        & (t >= tb.survey_window_s[0]) & (t <= tb.survey_window_s[1]))
                if both.any():
                    sep = min(sep, float(d[both].min()))
                air = (ta.alt_agl_m > 1.0) & (tb.alt_agl_m > 1.0)
                if air.any():
                    sep_air = min(sep_air, float(d[air].min()))
    starts = [v.start_t for v in sims if v.start_t is not None]
    ends = [v.landed_t for v in sims if v.landed_t is not None]
    mission_time = (max(ends) - min(starts)) if starts and ends else math.nan
    return FlownResult(tracks=tracks, mission_time_s=mission_time, per_uav_time_s=per_uav,
                       min_separation_m=sep, min_separation_airborne_m=sep_air,
                       min_separation_rule=SEPARATION_RULE, waypoints=checks, flavour=flavour,
                       speedup=speedup, achieved_speedup=world.achieved_speedup,
                       wall_time_s=wall_s, uploads=uploads, sync_start_t_s=sync_t)


def simulate_schedule(plan, *, flavour: str = PX4, speedup: float = 50.0, progress=None,
                      link_timeout_s: Optional[float] = None) -> FlownResult:
    """Fly a plan's schedule of sorties (``plan.fleet.sorties``): round r flies every UAV's
    r-th sortie with :func:`simulate_plan` (uploaded, started, flown, landed and disarmed;
    launches from the shared home staggered as there), each round on fresh simulated
    vehicles, i.e. with a swapped, full battery. The result holds every sortie's track
    (times shifted to the schedule's take-off of each sortie), all waypoint checks, the
    separation within each round (sorties of different rounds are not flown at once here,
    so pairs across rounds are not measured) and ``mission_time_s`` the flown makespan:
    per UAV its sorties' flown times plus the planned swaps."""
    sorties = list(plan.fleet.sorties)
    rounds = sorted({s.index for s in sorties})
    swap_s = {}
    for s in sorties:   # the planned swap: gap between a UAV's consecutive sorties
        swap_s.setdefault(s.uav, [])
        swap_s[s.uav].append(s)
    tracks, checks, per_uav, uploads = [], [], [], []
    sep, sep_air = math.inf, math.inf
    flown_by_uav: dict[int, float] = {}
    wall, ach = 0.0, []
    for r in rounds:
        group = [s for s in sorties if s.index == r]
        missions = [plan.missions[s.tour] for s in group]
        res = simulate_plan(missions, plan.terrain, plan.vehicle, flavour=flavour,
                            speedup=speedup, progress=progress, link_timeout_s=link_timeout_s,
                            camera=plan.camera)
        wall += res.wall_time_s
        ach.append(res.achieved_speedup)
        uploads += res.uploads
        checks += res.waypoints
        sep = min(sep, res.min_separation_m)
        sep_air = min(sep_air, res.min_separation_airborne_m)
        for s, tr, t in zip(group, res.tracks, res.per_uav_time_s):
            shift = s.start_s - (tr.start_t_s or 0.0)
            tracks.append(FlownTrack(tr.uav_id, tr.t_s + shift, tr.xyz_m, tr.alt_agl_m,
                                     [(k, tt + shift, *rest) for k, tt, *rest in tr.reached],
                                     None if tr.start_t_s is None else tr.start_t_s + shift,
                                     None if tr.landed_t_s is None else tr.landed_t_s + shift,
                                     tuple(w + shift for w in tr.survey_window_s),
                                     tr.terrain_contacts,
                                     captures=[replace(c, t_s=c.t_s + shift)
                                               for c in tr.captures],
                                     videos=[[a + shift, None if b is None else b + shift]
                                             for a, b in tr.videos],
                                     battery_min_fraction=tr.battery_min_fraction,
                                     battery_failsafe_t_s=None if tr.battery_failsafe_t_s is None
                                     else tr.battery_failsafe_t_s + shift))
            per_uav.append(t)
            flown_by_uav[s.uav] = flown_by_uav.get(s.uav, 0.0) + t
    n_by_uav: dict[int, int] = {}
    for s in sorties:
        n_by_uav[s.uav] = n_by_uav.get(s.uav, 0) + 1
    gaps = {}
    for u, ss in swap_s.items():
        ss.sort(key=lambda s: s.index)
        gaps[u] = sum(b.start_s - (a.start_s + a.duration_s) for a, b in zip(ss, ss[1:]))
    makespan = max(flown_by_uav[u] + gaps.get(u, 0.0) for u in flown_by_uav)
    return FlownResult(tracks=tracks, mission_time_s=makespan, per_uav_time_s=per_uav,
                       min_separation_m=sep, min_separation_airborne_m=sep_air,
                       min_separation_rule=SEPARATION_RULE + " (within each round of sorties)",
                       waypoints=checks, flavour=flavour, speedup=speedup,
                       achieved_speedup=float(np.mean(ach)) if ach else 0.0,
                       wall_time_s=wall, uploads=uploads)


def tracks_for_certificate(result: FlownResult) -> list[np.ndarray]:
    """Tracks as (k, 4) arrays t_s, x_m, y_m, alt_agl_m (mission/coverage/flown.py's layout)."""
    return [np.column_stack([tr.t_s, tr.xyz_m[:, 0], tr.xyz_m[:, 1], tr.alt_agl_m])
            for tr in result.tracks]


#: a photo counts for coverage if the gimbal pointed this close to straight down (deg)
NADIR_TOLERANCE_DEG = 1.0


def capture_positions_m(result: FlownResult, terrain, *, with_heading: bool = False
                        ) -> np.ndarray:
    """(k, 3) x, y, altitude AGL of every nadir photo of the flight (oblique ones, taken with
    the gimbal not pointed down, are left out: they do not show the footprint planned);
    ``with_heading`` adds a fourth column, the heading in compass degrees."""
    rows = [(c.x_m, c.y_m, c.z_amsl_m, math.degrees(c.heading_rad) % 360.0)
            for tr in result.tracks for c in tr.captures
            if abs(c.gimbal_pitch_deg + 90.0) <= NADIR_TOLERANCE_DEG]
    p = np.array(rows, float).reshape(-1, 4)
    if not with_heading:
        p = p[:, :3].copy()
    if len(p):
        p[:, 2] -= np.asarray(terrain.ground_amsl(p[:, 0], p[:, 1]), float)
    return p


def photo_yaw_error_deg(photo_yaw_deg: np.ndarray, planned_yaw_deg: np.ndarray
                        ) -> Optional[float]:
    """The largest angle (degrees) between a photo's footprint yaw and the nearest planned
    one, modulo 180° (a rectangle turned by 180° is the same rectangle); None without
    photos."""
    photos = np.asarray(photo_yaw_deg, float).reshape(-1, 1)
    planned = np.unique(np.mod(np.asarray(planned_yaw_deg, float).reshape(-1), 180.0))
    if not len(photos) or not len(planned):
        return None
    d = np.abs(np.mod(photos - planned[None, :] + 90.0, 180.0) - 90.0)
    return round(float(d.min(axis=1).max()), 4)


def video_tracks(result: FlownResult) -> list[np.ndarray]:
    """The parts of the tracks (certificate layout) recorded on video."""
    out = []
    for tr, full in zip(result.tracks, tracks_for_certificate(result)):
        for start, stop in tr.videos:
            stop = tr.t_s[-1] if stop is None else stop
            keep = (full[:, 0] >= start) & (full[:, 0] <= stop)
            if keep.sum() >= 2:
                out.append(full[keep])
    return out


def simulate_and_certify(plan, *, flavour: str = PX4, speedup: float = 50.0,
                         progress=None, link_timeout_s: Optional[float] = None) -> dict:
    """Fly a plan.SurveyPlan in the simulator; the report's ``flown`` section.

    The flown coverage (``coverage_fraction``) is the plan's own certifier applied to the
    photos the simulated cameras took (position and altitude of each, gimbal pointed down;
    mission/coverage/flown.py): a picture not taken covers nothing. With video, the track
    samples recorded on video are the camera positions instead. ``track_coverage_fraction``
    is the same certifier on camera positions sampled along the whole flown tracks, counting
    samples at or above the lowest planned vantage altitude minus δ (take-off and landing
    below it do not count), spaced max(0.5 m, min(2δ, R_min/10)) apart (R_min the smallest
    planned footprint radius): what the aircraft flew over, not what it photographed.
    """
    from ..mission.coverage.flown import capture_certificate, flown_certificate
    from ..pipeline import choose_certifier

    yaw_error = None

    counts: dict[int, int] = {}
    for s in plan.fleet.sorties:
        counts[s.uav] = counts.get(s.uav, 0) + 1
    scheduled = any(c > 1 for c in counts.values())
    if scheduled:   # several flights per UAV: fly the schedule, round by round
        result = simulate_schedule(plan, flavour=flavour, speedup=speedup, progress=progress,
                                   link_timeout_s=link_timeout_s)   # flies plan.camera
    else:
        result = simulate_plan(plan.missions, plan.terrain, plan.vehicle, flavour=flavour,
                               speedup=speedup, progress=progress, fleet=plan.fleet,
                               link_timeout_s=link_timeout_s, camera=plan.camera)
    limits = plan.limits
    alts = np.asarray(plan.vantage.alt_m, float)
    radii = np.asarray(plan.vantage.footprint_radius_m, float)
    min_alt = float(alts.min()) - limits.delta_m if len(alts) else limits.min_alt_m
    r_min = float(radii.min()) if len(radii) else limits.delta_m
    spacing = max(0.5, min(2.0 * limits.delta_m, 0.1 * r_min))
    certify = choose_certifier(plan.terrain)
    track_cert = flown_certificate(tracks_for_certificate(result), plan.terrain, plan.camera,
                                   certify, min_alt_m=min_alt, spacing_m=spacing)
    photos = capture_positions_m(result, plan.terrain)
    videos = video_tracks(result)
    if videos and not len(photos):
        cert = flown_certificate(videos, plan.terrain, plan.camera, certify,
                                 min_alt_m=min_alt, spacing_m=spacing)
        basis = "video"
    elif getattr(plan.vantage, "yaw_deg", None) is not None:
        # rectangle footprints: each photo's rectangle at its position, altitude and heading
        # (with obstacles or a DEM: the camera's pyramid at that heading, in line of sight)
        # the camera as it is: each photo's yaw is known, so no yaw tolerance
        from ..mission.coverage.rect import certify_rectangles
        from ..mission.types import VantageSet
        from ..pipeline import needs_line_of_sight
        ph = capture_positions_m(result, plan.terrain, with_heading=True)
        camera = plan.camera.model_copy(update={"yaw_tolerance_deg": 0.0})
        vs = VantageSet(xy_m=ph[:, :2].copy(), alt_m=ph[:, 2].copy(),
                        footprint_radius_m=camera.footprint_radius_m(1.0) * ph[:, 2],
                        method="flown-captures", yaw_deg=ph[:, 3].copy())
        cert = (certify(vs, plan.terrain, camera) if needs_line_of_sight(plan.terrain)
                else certify_rectangles(vs, plan.terrain, camera))
        basis = "photos"
        yaw_error = photo_yaw_error_deg(ph[:, 3], plan.vantage.yaw_deg)
    else:
        cert = capture_certificate(photos, plan.terrain, plan.camera, certify)
        basis = "photos"
    from ..mission.safety.certificate import certify_flown_tracks

    out = result.to_report()
    # the ground is judged from the first time a track reaches the survey band (minus δ)
    # to the last: the climb-out and the landing start and end on it
    out["path_safety"] = certify_flown_tracks([tr.xyz_m for tr in result.tracks],
                                              plan.terrain, limits, cruise_above_m=min_alt)
    out.update({
        "coverage_fraction": float(cert.fraction_seen),
        "coverage_certified": bool(cert.certified),
        "uncovered_area_m2": float(cert.uncovered_area_m2),
        "coverage_method": cert.method,
        "coverage_basis": basis,
        "nadir_photos": int(len(photos)),
        "track_coverage_fraction": float(track_cert.fraction_seen),
        "track_coverage_certified": bool(track_cert.certified),
        "coverage_sample_spacing_m": spacing,
        "coverage_min_alt_agl_m": min_alt,
        "mission_time_s": out["flown_mission_time_s"],
        "uploads_verified": [bool(u.ok and u.verified) for u in result.uploads],
    })
    if yaw_error is not None:
        out["photo_yaw_error_deg_max"] = yaw_error
    if getattr(plan.vehicle, "endurance_s", None) is not None:
        out["battery_min_fraction"] = round(min(tr.battery_min_fraction
                                                for tr in result.tracks), 4)
        out["battery_failsafes"] = sum(tr.battery_failsafe_t_s is not None
                                       for tr in result.tracks)
        if scheduled:
            out["sorties_flown"] = [
                {"uav": tr.uav_id, "flown_s": None if not math.isfinite(t) else round(t, 3),
                 "battery_min_fraction": round(tr.battery_min_fraction, 4),
                 "battery_failsafe": tr.battery_failsafe_t_s is not None}
                for tr, t in zip(result.tracks, result.per_uav_time_s)]
    return out
