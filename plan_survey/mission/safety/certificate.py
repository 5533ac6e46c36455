"""Path-safety certificate: the path an autopilot flies from a *written* mission clears every
no-fly zone, obstacle and the terrain.

Independent of the planners (its own code path, like the coverage certificate): it reads the
MAVLink items back (lat/lon → local frame, the item's altitude frame → AMSL) and rebuilds the
path as PX4 and ArduPilot fly it:

* **take-off** — a multirotor climbs vertically over the launch point to the NAV_TAKEOFF
  altitude; a fixed wing climbs *straight ahead*, towards the next positional item, at its
  climb gradient v_ver / airspeed, and then flies straight on;
* **every straight leg** between consecutive positional items (NAV_WAYPOINT, NAV_LOITER_TO_ALT,
  NAV_LAND's approach), altitude linear along the leg;
* **the return** — NAV_RETURN_TO_LAUNCH flies straight home at the altitude it has (both
  autopilots only *climb* to their return altitude, so the leg at the last altitude is the
  lowest they fly), then a multirotor descends vertically over home; a fixed wing loiters over
  home on a circle of radius max(ρ, :data:`FIXED_WING_LOITER_RADIUS_M`), which is checked at
  the last altitude (its landing pattern is the autopilot's and is not part of this
  certificate).

The **corridor** of a leg is the leg widened horizontally by the tracking tolerance w
(:func:`corridor_half_width_m`: δ, plus the chord error of arcs for a fixed wing; a fixed
wing's leg that ends in a turn sharper than 35° is widened further by
:func:`turn_deviation_m`, how far a plane of turn radius ρ swings off the polyline there).
A leg is safe when

* no corridor point is inside a no-fly polygon (at any altitude): distance(leg, zone) ≥ w;
* every corridor point is at least c2 from every obstacle, horizontally (distance to the
  footprint ≥ c2) or vertically (≥ c2 above its top; frusta are taken as their bounding
  prism, conservative): the leg must not meet the solid ``footprint ⊕ (c2 + w)`` ×
  (−∞, top + c2). Exact: the 2-D leg is clipped by a *circumscribed* polygonal buffer (never
  smaller than the true one), which gives parameter intervals, and altitude is linear along
  the leg, so the lowest point of each interval is at one of its ends;
* the leg is at least c2 above the terrain: on a DEM judged against the highest post of
  every grid cell that the corridor can meet (the bilinear surface never exceeds the highest
  corner of its cell), the leg cut in pieces no longer than half a post spacing, each piece
  judged at its lowest end. On flat ground: altitude ≥ ground + c2. The climb and descent
  over the launch point start and end on the ground and are not judged against it.

Obstacle tops stand on the highest DEM post of their footprint (conservative on slopes).
``min_clearance_m`` is measured at samples every :data:`CLEARANCE_SAMPLE_M` along each leg
(and at the exact clip ends): the smaller of the obstacle clearance max(horizontal distance −
w, height above top) and the height above the corridor's highest terrain; the pass/fail
verdict itself is the exact test above.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Optional, Sequence

import numpy as np
import shapely

from ...models import FixedWing, Limits, Vehicle
from ...terrain.dem import Dem
from ...terrain.model import Terrain
from ...mavlink import enums as mavlink  # plain ints: pymavlink is a start-up cost
from ..types import Mission

#: loiter radius (m) a fixed wing circles home on at the end of RTL (ArduPilot WP_LOITER_RAD
#: defaults to 60 m, PX4 NAV_LOITER_RAD to 80 m): the larger, or ρ if larger still
FIXED_WING_LOITER_RADIUS_M = 80.0
#: largest turn (rad) between two waypoints on a fixed wing's arcs (the waypoint rule of
#: tours_fixedwing): an aircraft flying the arc is within ρ(1 − cos(step/2)) of the chord
FIXED_WING_ARC_STEP_RAD = math.radians(30.0)
#: sample spacing (m) of the reported clearance
CLEARANCE_SAMPLE_M = 0.5
#: polygonal buffers use this many segments per quarter circle; distances are divided by
#: cos(π / (4·quad_segs)) so that the polygon circumscribes the true buffer
_QUAD_SEGS = 16
_CIRCUMSCRIBE = 1.0 / math.cos(math.pi / (4 * _QUAD_SEGS))
_TOL_M = 1e-6

_POSITIONAL = {mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_TO_ALT,
               mavlink.MAV_CMD_NAV_LOITER_UNLIM, mavlink.MAV_CMD_NAV_LOITER_TIME,
               mavlink.MAV_CMD_NAV_LOITER_TURNS, mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT}
_FRAME_RELATIVE = {mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
_FRAME_AMSL = {mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT}
_FRAME_TERRAIN = {mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}


def corridor_half_width_m(vehicle: Vehicle, limits: Limits) -> float:
    """Tracking tolerance w (m) by which a leg is widened on each side: δ for a multirotor
    (it passes within δ of each waypoint and cuts corners inside its acceptance sphere); for
    a fixed wing also the chord error ρ(1 − cos(15°)) of the arcs it flies between
    waypoints placed every ≤ 30° of turn."""
    w = float(limits.delta_m)
    if isinstance(vehicle, FixedWing):
        w += vehicle.min_turn_radius_m * (1.0 - math.cos(FIXED_WING_ARC_STEP_RAD / 2.0))
    return w


@dataclass(frozen=True)
class Leg:
    """A straight piece of the flown path, local frame (m), z AMSL (m) at both ends.

    ``kind``: ``takeoff``, ``climb-out``, ``leg``, ``return``, ``approach`` or ``landing``;
    ``item_seq`` the mission item that the leg flies to (None for the return); ``terrain_frame``:
    z is then the height above the terrain (AGL) and the autopilot follows the ground.
    ``takeoff`` and ``landing`` are the pieces within c2 of the launch point's ground (not judged
    against the ground they start and end on); ``climb-out`` and ``approach`` the rest of a fixed
    wing's straight climb and glide, judged like any leg."""

    a_m: np.ndarray
    b_m: np.ndarray
    kind: str
    index: int
    item_seq: Optional[int]
    terrain_frame: bool = False
    extra_w_m: float = 0.0     # corridor widening (m) for a fixed wing's sharp turn at an end

    @property
    def length_2d_m(self) -> float:
        return float(np.hypot(*(self.b_m[:2] - self.a_m[:2])))


@dataclass(frozen=True)
class Violation:
    """One leg that is not safe: what it meets and its clearance there (m, negative inside)."""

    uav_id: int
    leg_index: int
    item_seq: Optional[int]
    kind: str
    hazard: str          # "obstacle 3", "no-fly zone 0", "terrain"
    clearance_m: float

    def describe(self) -> str:
        what = ("take-off climb" if self.kind in ("takeoff", "climb-out") else
                "return home" if self.kind == "return" else
                "landing approach" if self.kind in ("approach", "landing") else
                f"leg into item {self.item_seq}")
        return (f"uav-{self.uav_id} leg {self.leg_index} ({what}) meets {self.hazard} "
                f"(clearance {self.clearance_m:.2f} m)")


@dataclass(frozen=True)
class PathSafetyCertificate:
    """Verdict over every leg of every mission. ``certified`` only when no leg violates."""

    certified: bool
    min_clearance_m: float
    legs_checked: int
    violations: Sequence[Violation]
    worst_leg: Optional[dict]
    corridor_half_width_m: float
    clearance_m: float
    per_uav_min_clearance_m: dict = field(default_factory=dict)

    def as_report(self) -> dict:
        return {"certified": self.certified,
                "min_clearance_m": (None if not math.isfinite(self.min_clearance_m)
                                    else round(self.min_clearance_m, 3)),
                "required_clearance_m": self.clearance_m,
                "corridor_half_width_m": round(self.corridor_half_width_m, 3),
                "legs_checked": self.legs_checked,
                "unsafe_legs": len(self.violations),
                "worst_leg": self.worst_leg,
                "method": "exact segment-prism and segment-polygon; DEM cell maxima"}


# --------------------------------------------------------------------------- hazards

@dataclass(frozen=True, eq=False)
class Hazards:
    """The geometry the certificate judges against, built once per terrain."""

    terrain: Terrain
    w_m: float
    c2_m: float
    dem: Optional[Dem]
    footprints: tuple
    obstacle_tops_amsl_m: np.ndarray
    obstacle_zones: tuple          # footprint ⊕ (c2 + w), circumscribed
    obstacle_tree: object
    no_fly: tuple
    no_fly_tree: object

    @classmethod
    def build(cls, terrain: Terrain, w_m: float, c2_m: float) -> "Hazards":
        dem = terrain.elevation if isinstance(terrain.elevation, Dem) else None
        footprints = tuple(ob.footprint for ob in terrain.obstacles)
        tops = np.array([cell_max_amsl_m(terrain, dem, fp.bounds) + ob.height_m
                         for fp, ob in zip(footprints, terrain.obstacles)], float)
        zones = tuple(fp.buffer((c2_m + w_m) * _CIRCUMSCRIBE, quad_segs=_QUAD_SEGS)
                      for fp in footprints)
        for z in zones:
            shapely.prepare(z)
        no_fly = tuple(terrain.no_fly)
        for z in no_fly:
            shapely.prepare(z)
        return cls(terrain=terrain, w_m=w_m, c2_m=c2_m, dem=dem, footprints=footprints,
                   obstacle_tops_amsl_m=tops, obstacle_zones=zones,
                   obstacle_tree=shapely.STRtree(zones) if zones else None,
                   no_fly=no_fly, no_fly_tree=shapely.STRtree(no_fly) if no_fly else None)


def cell_max_amsl_m(terrain: Terrain, dem: Optional[Dem], bounds) -> float:
    """Highest ground (m AMSL) anywhere in the box ``bounds`` (xmin, ymin, xmax, ymax): the
    highest post of every DEM cell the box meets (queries outside the DEM clamp to its edge,
    as the DEM's own bilinear query does); flat ground otherwise."""
    if dem is None:
        if terrain.elevation is not None:  # a plain function: sample it densely (no bound)
            xmin, ymin, xmax, ymax = bounds
            gx, gy = np.meshgrid(np.linspace(xmin, xmax, 9), np.linspace(ymin, ymax, 9))
            return float(np.max(terrain.ground_amsl(gx, gy)))
        return float(terrain.ground_amsl_m)
    return float(_dem_box_max(dem, *bounds))


def _dem_box_posts(dem: Dem, xmin, ymin, xmax, ymax):
    """Post index ranges (i0, j0, i1, j1), inclusive, of the cells meeting each box."""
    ny, nx = dem.shape
    i0 = np.clip(np.floor((np.asarray(xmin) - dem.x0_m) / dem.res_m), 0, nx - 1).astype(int)
    i1 = np.clip(np.ceil((np.asarray(xmax) - dem.x0_m) / dem.res_m), 0, nx - 1).astype(int)
    j0 = np.clip(np.floor((np.asarray(ymin) - dem.y0_m) / dem.res_m), 0, ny - 1).astype(int)
    j1 = np.clip(np.ceil((np.asarray(ymax) - dem.y0_m) / dem.res_m), 0, ny - 1).astype(int)
    return i0, j0, i1, j1


def _dem_box_max(dem: Dem, xmin, ymin, xmax, ymax):
    """Highest post of the cells meeting each box (arrays or scalars)."""
    i0, j0, i1, j1 = _dem_box_posts(dem, xmin, ymin, xmax, ymax)
    if np.ndim(i0) == 0:
        return dem.z_m[j0:j1 + 1, i0:i1 + 1].max()
    return np.array([dem.z_m[b:d + 1, a:c + 1].max() for a, b, c, d in zip(i0, j0, i1, j1)])


def _dem_box_min(dem: Dem, xmin, ymin, xmax, ymax) -> float:
    """Lowest post of the cells meeting one box."""
    i0, j0, i1, j1 = _dem_box_posts(dem, xmin, ymin, xmax, ymax)
    return float(dem.z_m[j0:j1 + 1, i0:i1 + 1].min())


# --------------------------------------------------------------------------- one leg

def _interval_ends(leg_2d, zone, a, b) -> list[tuple[float, float]]:
    """Parameter intervals [t0, t1] ⊂ [0, 1] where the 2-D leg a→b lies in ``zone``."""
    d = b[:2] - a[:2]
    L2 = float(d @ d)
    if L2 <= 1e-18:
        return [(0.0, 1.0)] if zone.intersects(shapely.Point(a[:2])) else []
    inter = leg_2d.intersection(zone)
    out = []
    for g in getattr(inter, "geoms", [inter]):
        if g.is_empty:
            continue
        c = np.asarray(g.coords)[:, :2] if g.geom_type != "Point" else np.asarray(g.coords)
        t = ((c - a[:2]) @ d) / L2
        out.append((float(np.clip(t.min(), 0, 1)), float(np.clip(t.max(), 0, 1))))
    return out


def leg_violations(leg: Leg, hz: Hazards) -> list[tuple[str, float]]:
    """(hazard name, clearance m) for every hazard the leg's corridor meets (exact test)."""
    a, b = leg.a_m, leg.b_m
    out: list[tuple[str, float]] = []
    seg = None
    if hz.no_fly_tree is not None or hz.obstacle_tree is not None:
        seg = shapely.LineString([a[:2], b[:2]]) if leg.length_2d_m > 1e-9 \
            else shapely.Point(a[:2])
    # no-fly zones, at any altitude
    if hz.no_fly_tree is not None:
        for k in hz.no_fly_tree.query(seg, predicate="dwithin", distance=hz.w_m):
            d = float(shapely.distance(seg, hz.no_fly[k]))
            if d < hz.w_m - _TOL_M:
                out.append((f"no-fly zone {k}", d - hz.w_m))
    # obstacles: footprint ⊕ (c2 + w) × (−∞, top + c2)
    if hz.obstacle_tree is not None:
        for k in hz.obstacle_tree.query(seg):
            floor = hz.obstacle_tops_amsl_m[k] + hz.c2_m
            for t0, t1 in _interval_ends(seg, hz.obstacle_zones[k], a, b):
                z_lo = _z_low_amsl(leg, hz, t0, t1)
                if z_lo < floor - _TOL_M:
                    out.append((f"obstacle {_obstacle_name(hz, k)}",
                                z_lo - hz.obstacle_tops_amsl_m[k]))
                    break
    # terrain (not for the climb and descent over the launch point)
    if leg.kind not in ("takeoff", "landing"):
        lowest = _terrain_clearance_m(leg, hz)
        if lowest < hz.c2_m - _TOL_M:
            out.append(("terrain", lowest))
    return out


def _obstacle_name(hz: Hazards, k: int) -> str:
    fi = hz.terrain.obstacles[k].feature_index
    return f"{k}" if fi is None else f"{k} (feature {fi})"


def terrain_piece_m(res_m: float, w_m: float) -> float:
    """Length (m) of the pieces a leg is cut into for the DEM test: at most half a post
    spacing and at most w (so a piece's box is little larger than its corridor), ≥ 0.5 m."""
    return max(0.5, min(res_m / 2.0, w_m))


def _pieces(leg: Leg, hz: Hazards) -> np.ndarray:
    """Parameters 0 = t_0 < … < t_m = 1 cutting the leg into pieces of at most
    :func:`terrain_piece_m`."""
    step = terrain_piece_m(hz.dem.res_m, hz.w_m) if hz.dem is not None else math.inf
    n = max(1, int(math.ceil(leg.length_2d_m / step))) if math.isfinite(step) else 1
    return np.linspace(0.0, 1.0, n + 1)


def _z_low_amsl(leg: Leg, hz: Hazards, t0: float, t1: float) -> float:
    """Lowest AMSL altitude of the leg on [t0, t1] (linear; terrain frame: ground + AGL with
    the lowest ground of the corridor there)."""
    a, b = leg.a_m, leg.b_m
    z0 = a[2] + (b[2] - a[2]) * t0
    z1 = a[2] + (b[2] - a[2]) * t1
    if not leg.terrain_frame:
        return float(min(z0, z1))
    p0 = a[:2] + (b[:2] - a[:2]) * t0
    p1 = a[:2] + (b[:2] - a[:2]) * t1
    w = hz.w_m
    box = (min(p0[0], p1[0]) - w, min(p0[1], p1[1]) - w,
           max(p0[0], p1[0]) + w, max(p0[1], p1[1]) + w)
    if hz.dem is None:
        ground = float(hz.terrain.ground_amsl_m)
    else:
        ground = _dem_box_min(hz.dem, *box)
    return ground + float(min(z0, z1))


def _terrain_clearance_m(leg: Leg, hz: Hazards) -> float:
    """Lowest height (m) of the leg above the highest ground its corridor can meet."""
    a, b = leg.a_m, leg.b_m
    if leg.terrain_frame:  # the autopilot holds the height above ground
        return float(min(a[2], b[2]))
    if hz.dem is None and hz.terrain.elevation is None:
        # flat ground: one piece, its ends a and a + (b − a) (the arithmetic of the samples
        # below, without the arrays)
        za = float(a[2])
        return float(min(za, za + (float(b[2]) - za)) - hz.terrain.ground_amsl_m)
    t = _pieces(leg, hz)
    p = a[None, :] + (b - a)[None, :] * t[:, None]
    z_lo = np.minimum(p[:-1, 2], p[1:, 2])
    w = hz.w_m
    if hz.dem is None:
        if hz.terrain.elevation is None:
            return float(z_lo.min() - hz.terrain.ground_amsl_m)
        ground = np.array([cell_max_amsl_m(hz.terrain, None, (
            min(p[k, 0], p[k + 1, 0]) - w, min(p[k, 1], p[k + 1, 1]) - w,
            max(p[k, 0], p[k + 1, 0]) + w, max(p[k, 1], p[k + 1, 1]) + w))
            for k in range(len(p) - 1)])
        return float((z_lo - ground).min())
    ground = _dem_box_max(hz.dem, np.minimum(p[:-1, 0], p[1:, 0]) - w,
                          np.minimum(p[:-1, 1], p[1:, 1]) - w,
                          np.maximum(p[:-1, 0], p[1:, 0]) + w,
                          np.maximum(p[:-1, 1], p[1:, 1]) + w)
    return float((z_lo - ground).min())


def leg_clearance_m(leg: Leg, hz: Hazards) -> float:
    """Smallest clearance (m) along the leg, at samples every CLEARANCE_SAMPLE_M: obstacle
    clearance max(horizontal distance to the footprint − w, height above its top), and (except
    for take-off and landing) the height above the corridor's highest terrain."""
    a, b = leg.a_m, leg.b_m
    best = math.inf
    if leg.kind not in ("takeoff", "landing"):
        best = _terrain_clearance_m(leg, hz)
    if hz.obstacle_tree is None:
        return best
    seg = shapely.LineString([a[:2], b[:2]]) if leg.length_2d_m > 1e-9 else shapely.Point(a[:2])
    near = hz.obstacle_tree.query(seg, predicate="dwithin", distance=50.0)
    if len(near) == 0:
        return best
    n = max(2, int(math.ceil(max(leg.length_2d_m, abs(b[2] - a[2])) / CLEARANCE_SAMPLE_M)) + 1)
    t = np.linspace(0.0, 1.0, n)
    pts = a[None, :] + (b - a)[None, :] * t[:, None]
    xy = shapely.points(pts[:, :2])
    for k in near:
        d_h = shapely.distance(xy, hz.footprints[k]) - hz.w_m
        if leg.terrain_frame:
            z = np.array([_z_low_amsl(leg, hz, ti, ti) for ti in t])
        else:
            z = pts[:, 2]
        c = np.maximum(d_h, z - hz.obstacle_tops_amsl_m[k])
        best = min(best, float(c.min()))
    return best


# --------------------------------------------------------------------------- missions → legs

def mission_legs(mission: Mission, terrain: Terrain, vehicle: Vehicle,
                 clearance_m: float = 0.0) -> list[Leg]:
    """The straight legs an autopilot flies from ``mission`` (see the module docstring).

    A fixed wing's straight take-off and landing glide are split where they are ``clearance_m``
    (c2) above the launch or landing point's ground: the part below is not judged against the
    ground it starts or ends on, the rest is."""
    hx, hy = terrain.frame.to_local(mission.home_lon_deg, mission.home_lat_deg)
    home_xy = np.array([float(hx), float(hy)])
    home_ground = float(terrain.ground_amsl(home_xy[0], home_xy[1]))
    legs: list[Leg] = []
    pos: Optional[np.ndarray] = None   # x, y, z (AMSL, or AGL when terrain_frame)
    pos_terrain = False
    fixed_wing = isinstance(vehicle, FixedWing)
    items = list(mission.items)
    # every item's local x, y in one transform (per item, pyproj's call overhead dominates)
    item_x, item_y = terrain.frame.to_local([it.lon_deg for it in items],
                                            [it.lat_deg for it in items])
    row = {id(it): k for k, it in enumerate(items)}

    def add(a, b, kind, seq, terrain_frame=False):
        legs.append(Leg(np.asarray(a, float), np.asarray(b, float), kind, len(legs), seq,
                        terrain_frame))

    def item_point(it) -> tuple[np.ndarray, bool]:
        k = row[id(it)]
        x, y = float(item_x[k]), float(item_y[k])
        if it.frame in _FRAME_TERRAIN:
            return np.array([x, y, it.z_m]), True
        if it.frame in _FRAME_RELATIVE:
            return np.array([x, y, it.z_m + home_ground]), False
        if it.frame in _FRAME_AMSL:
            return np.array([x, y, it.z_m]), False
        raise ValueError(f"item {it.seq}: frame {it.frame} is not a global position frame")

    def same_frame(p, p_terrain, q_terrain, ref_xy):
        """Express p in the frame of the next point (mixed frames: via the ground)."""
        if p_terrain == q_terrain:
            return p
        g = float(terrain.ground_amsl(ref_xy[0], ref_xy[1]))
        return np.array([p[0], p[1], p[2] + g if p_terrain else p[2] - g])

    def add_split(a, b, low_kind, high_kind, seq, ground_amsl, low_first):
        """A straight climb (a low, b high) or glide (a high, b low), split where it is c2
        above ``ground_amsl``: the low piece gets ``low_kind``, the high one ``high_kind``."""
        lo, hi = (a, b) if low_first else (b, a)
        level = ground_amsl + clearance_m
        if clearance_m <= 0.0:   # no split asked for: the whole climb is the low kind
            add(a, b, low_kind, seq)
            return
        if not lo[2] < level < hi[2]:
            add(a, b, high_kind if lo[2] >= level else low_kind, seq)
            return
        mid = lo + (hi - lo) * ((level - lo[2]) / (hi[2] - lo[2]))
        first, second = (low_kind, high_kind) if low_first else (high_kind, low_kind)
        add(a, mid, first, seq)
        add(mid, b, second, seq)

    def next_positional(k):
        for it in items[k + 1:]:
            if it.command in _POSITIONAL or it.command == mavlink.MAV_CMD_NAV_LAND:
                return item_point(it)[0]
        return None

    for k, it in enumerate(items):
        if it.command == mavlink.MAV_CMD_NAV_TAKEOFF:
            top, top_terrain = item_point(it)
            if not (math.isfinite(it.lat_deg) and abs(it.lat_deg) > 0):
                top[:2] = home_xy
            start = np.array([top[0], top[1], home_ground])
            if top_terrain:
                top = np.array([top[0], top[1], top[2] + home_ground])
            if fixed_wing:
                # straight ahead until the altitude is reached, however near the next item:
                # towards the item's own position when it has one (PX4 climbs towards it;
                # ArduPilot on the heading it is launched on, which the plan states), else
                # towards the next positional item
                start = np.array([home_xy[0], home_xy[1], home_ground])
                d = top[:2] - start[:2]
                if float(np.hypot(*d)) < 1.0:
                    ahead = next_positional(k)
                    d = ahead[:2] - start[:2] if ahead is not None else np.array([1.0, 0.0])
                n = float(np.hypot(*d)) or 1.0
                gradient = vehicle.v_ver_m_s / vehicle.speed_m_s
                run = (top[2] - home_ground) / gradient if gradient > 0 else n
                top = np.array([start[0] + d[0] / n * run, start[1] + d[1] / n * run, top[2]])
                add_split(start, top, "takeoff", "climb-out", it.seq, home_ground, True)
            else:
                add(start, top, "takeoff", it.seq)
            pos, pos_terrain = top, False
        elif it.command in _POSITIONAL:
            q, q_terrain = item_point(it)
            if pos is None:   # no take-off item: from the ground at home
                pos, pos_terrain = np.array([home_xy[0], home_xy[1], home_ground]), False
                add(pos, np.array([home_xy[0], home_xy[1], q[2] if not q_terrain
                                   else q[2] + home_ground]), "takeoff", it.seq)
                pos = legs[-1].b_m
            add(same_frame(pos, pos_terrain, q_terrain, pos[:2]), q, "leg", it.seq, q_terrain)
            pos, pos_terrain = q, q_terrain
        elif it.command == mavlink.MAV_CMD_NAV_LAND and fixed_wing and pos is not None:
            # a straight glide from the last item to the touchdown point (both autopilots
            # fly the landing approach from the previous waypoint)
            q, _ = item_point(it)
            if not (math.isfinite(it.lat_deg) and abs(it.lat_deg) > 0):
                q[:2] = pos[:2]
            ground = float(terrain.ground_amsl(q[0], q[1]))
            a = same_frame(pos, pos_terrain, False, pos[:2])
            add_split(a, np.array([q[0], q[1], ground]), "landing", "approach", it.seq,
                      ground, False)
            pos = None
            break
        elif it.command == mavlink.MAV_CMD_NAV_LAND:
            q, q_terrain = item_point(it)
            if not (math.isfinite(it.lat_deg) and abs(it.lat_deg) > 0):
                q[:2] = pos[:2]
            above = np.array([q[0], q[1], pos[2]])
            add(pos, above, "leg", it.seq, pos_terrain)
            ground = float(terrain.ground_amsl(q[0], q[1]))
            a = same_frame(above, pos_terrain, False, q[:2])
            add(a, np.array([q[0], q[1], ground]), "landing", it.seq)
            pos = None
            break
        elif it.command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH and pos is not None:
            z = pos[2]
            if pos_terrain:
                z = z + float(terrain.ground_amsl(*pos[:2]))
            start = np.array([pos[0], pos[1], z])
            over_home = np.array([home_xy[0], home_xy[1], z])
            add(start, over_home, "return", None)
            if fixed_wing:
                r = max(vehicle.min_turn_radius_m, FIXED_WING_LOITER_RADIUS_M)
                ang = np.linspace(0.0, 2 * math.pi, 37)
                ring = np.column_stack([home_xy[0] + r * np.cos(ang),
                                        home_xy[1] + r * np.sin(ang), np.full(37, z)])
                add(over_home, ring[0], "return", None)
                for p, q in zip(ring[:-1], ring[1:]):
                    add(p, q, "return", None)
            else:
                add(over_home, np.array([home_xy[0], home_xy[1], home_ground]), "landing", None)
            pos = None
            break
    if fixed_wing:
        legs = _widen_at_sharp_turns(legs, vehicle.min_turn_radius_m)
    return legs


#: turns (rad) between consecutive legs up to which a fixed wing follows the polyline within
#: the chord error of the corridor (its waypoints on arcs are ≤ 30° apart)
SHARP_TURN_RAD = math.radians(35.0)


def turn_deviation_m(turn_rad: float, rho_m: float) -> float:
    """How far (m) a fixed wing of turn radius ρ can leave the polyline at a waypoint where
    it turns by θ: overshooting it, ρ(1 − cos θ); cutting it, ρ(sec(θ/2) − 1); both counted,
    at most 2ρ (a reversal)."""
    if turn_rad <= SHARP_TURN_RAD:
        return 0.0
    if turn_rad >= math.pi - 1e-9:
        return 2.0 * rho_m
    e = rho_m * (1.0 - math.cos(turn_rad)) + rho_m * (1.0 / math.cos(turn_rad / 2.0) - 1.0)
    return min(2.0 * rho_m, e)


def _widen_at_sharp_turns(legs: list[Leg], rho_m: float) -> list[Leg]:
    """Each fixed-wing leg widened by the deviation of the sharper turn at its two ends."""
    def heading(leg):
        d = leg.b_m[:2] - leg.a_m[:2]
        return None if float(np.hypot(*d)) < 1e-6 else math.atan2(d[1], d[0])

    turns = [0.0] * (len(legs) + 1)      # turns[k]: at the start of leg k
    for k in range(1, len(legs)):
        h0, h1 = heading(legs[k - 1]), heading(legs[k])
        if h0 is not None and h1 is not None:
            turns[k] = abs((h1 - h0 + math.pi) % (2 * math.pi) - math.pi)
    out = []
    for k, leg in enumerate(legs):
        e = max(turn_deviation_m(turns[k], rho_m), turn_deviation_m(turns[k + 1], rho_m))
        out.append(replace(leg, extra_w_m=e) if e > 0 else leg)
    return out


# --------------------------------------------------------------------------- the certificate

def certify_paths(missions: Sequence[Mission], terrain: Terrain, vehicle: Vehicle,
                  limits: Limits) -> PathSafetyCertificate:
    """Check every leg of every mission (see the module docstring); never raises for an
    unsafe path, it reports it."""
    w = corridor_half_width_m(vehicle, limits)
    hz = Hazards.build(terrain, w, float(limits.clearance_m))
    violations: list[Violation] = []
    min_clear = math.inf
    per_uav = {}
    worst = None
    n_legs = 0
    legs_of = {}
    wider: dict[float, Hazards] = {}
    for m in missions:
        uav_min = math.inf
        legs_of[m.uav_id] = mission_legs(m, terrain, vehicle, float(limits.clearance_m))
        for leg in legs_of[m.uav_id]:
            n_legs += 1
            hz_leg = hz
            if leg.extra_w_m > 0:   # a fixed wing's sharp turn: a wider corridor
                key = round(leg.extra_w_m, 3)
                if key not in wider:
                    wider[key] = Hazards.build(terrain, w + key, float(limits.clearance_m))
                hz_leg = wider[key]
            bad = leg_violations(leg, hz_leg)
            c = leg_clearance_m(leg, hz_leg)
            for hazard, clearance in bad:
                violations.append(Violation(m.uav_id, leg.index, leg.item_seq, leg.kind,
                                            hazard, clearance))
                c = min(c, clearance)
            if c < uav_min:
                uav_min = c
            if c < min_clear:
                min_clear = c
                worst = (m.uav_id, leg, bad[0][0] if bad else None, c)
        per_uav[m.uav_id] = uav_min
    if violations:   # the worst leg is the unsafe one deepest in its hazard
        v = min(violations, key=lambda v: v.clearance_m)
        worst = (v.uav_id, legs_of[v.uav_id][v.leg_index], v.hazard, v.clearance_m)
    worst_leg = None
    if worst is not None:
        uav, leg, hazard, c = worst
        worst_leg = {"uav": uav, "index": leg.index, "item_seq": leg.item_seq,
                     "kind": leg.kind, "obstacle": hazard, "clearance_m": round(c, 3),
                     "from_m": [round(float(x), 2) for x in leg.a_m],
                     "to_m": [round(float(x), 2) for x in leg.b_m]}
        if violations:
            worst_leg["description"] = v.describe()
    return PathSafetyCertificate(certified=not violations, min_clearance_m=min_clear,
                                 legs_checked=n_legs, violations=violations, worst_leg=worst_leg,
                                 corridor_half_width_m=w, clearance_m=float(limits.clearance_m),
                                 per_uav_min_clearance_m=per_uav)


# --------------------------------------------------------------------------- flown tracks

def certify_flown_tracks(tracks_xyz_amsl: Sequence[np.ndarray], terrain: Terrain,
                         limits: Limits, *, cruise_above_m: Optional[float] = None) -> dict:
    """The simulator's proof: every sample of every flown track (x, y, z AMSL in the local
    frame) checked against the same hazards as the planned path.

    A sample is unsafe when it is inside a no-fly zone, or its clearance to an obstacle
    (max(horizontal distance to the footprint, height above the top)) or to the ground
    beneath (bilinear DEM) is below c2 − δ: the plan keeps c2 from the edge of a corridor
    δ wide, so an aircraft tracking within δ of it keeps at least c2 − δ. The ground is not
    judged while climbing out over the launch point before the first time the track is
    ``cruise_above_m`` (default c2) above the ground, nor after the last time (the landing).
    """
    c2, delta = float(limits.clearance_m), float(limits.delta_m)
    floor = c2 - delta
    hz = Hazards.build(terrain, 0.0, c2)
    min_clear = math.inf
    unsafe = 0
    worst = None
    n = 0
    for uav, tr in enumerate(tracks_xyz_amsl, start=1):
        p = np.asarray(tr, float).reshape(-1, 3)
        if len(p) == 0:
            continue
        n += len(p)
        pts = shapely.points(p[:, :2])
        clear = np.full(len(p), math.inf)
        inside = np.zeros(len(p), bool)
        for zone in hz.no_fly:
            inside |= shapely.contains_xy(zone, p[:, 0], p[:, 1])
        for k, fp in enumerate(hz.footprints):
            d = shapely.distance(pts, fp)
            c = np.maximum(d, p[:, 2] - hz.obstacle_tops_amsl_m[k])
            clear = np.minimum(clear, c)
        height = p[:, 2] - terrain.ground_amsl(p[:, 0], p[:, 1])
        up = np.flatnonzero(height >= max(c2, cruise_above_m or 0.0))
        if len(up):
            judged = np.zeros(len(p), bool)
            judged[up[0]:up[-1] + 1] = True
            clear = np.where(judged, np.minimum(clear, height), clear)
        bad = inside | (clear < floor - 1e-9)
        unsafe += int(bad.sum())
        k = int(np.argmin(clear))
        if clear[k] < min_clear:
            min_clear = float(clear[k])
            worst = {"uav": uav, "sample": k, "xyz_m": [round(float(v), 2) for v in p[k]]}
        if inside.any() and (worst is None or "no_fly" not in worst):
            j = int(np.flatnonzero(inside)[0])
            worst = {"uav": uav, "sample": j, "no_fly": True,
                     "xyz_m": [round(float(v), 2) for v in p[j]]}
    return {"certified": unsafe == 0,
            "min_clearance_m": None if not math.isfinite(min_clear) else round(min_clear, 3),
            "required_min_clearance_m": round(floor, 3),
            "samples_checked": n, "unsafe_samples": unsafe, "worst_sample": worst}
