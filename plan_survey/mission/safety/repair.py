"""Safe flight paths: tour legs that would cut an obstacle, a no-fly zone or the terrain are
replaced by a climb over it or a detour around it, whichever is quicker.

The autopilot flies straight between consecutive waypoints (and from the take-off point over
home to the first one, and from the last one straight home at its altitude: RTL). For every
such leg this module asks, by its own dense sampling (not the certificate's code, which judges
the written mission afterwards), whether the corridor (the leg widened by w =
:func:`.path_certificate.corridor_half_width_m`) keeps c2 + :data:`PLANNER_MARGIN_M` from every
obstacle (horizontally, or above its top), w + margin from every no-fly zone, and c2 + margin
above the highest ground the corridor can meet. A blocked leg a→b becomes the quickest of

* **climb** — up over a, straight at the altitude H that clears every obstacle and the ground
  under the leg, down to b (not over a no-fly zone; H within the ceiling Z_max);
* **go around** — the shortest 2-D path around the blocking footprints (buffered by c2 + w +
  2·margin) and the no-fly zones (by w + 2·margin): Dijkstra over the visibility graph of the
  buffered polygons' corners (shapely does the buffering), altitude linear from a to b;
* **climb and go around** — the detour flown at H, for legs that meet both.

A multirotor's blocked leg is replaced together with up to :data:`DETOUR_WINDOW_WAYPOINTS`
shaping waypoints either side (a wider window joins the tour where it turns less), and the
candidates (every window × climb / around / wider berths / both / the straight chord) are
compared by their time spliced into the planner's path under the velocity model
(:mod:`.velocity`), the corners rounded as the autopilot flies them
(:func:`rounded_polyline`); the tour's time grows by the spliced path's time over the
planner's path's. A fixed wing's detours are timed as length over airspeed.

A fixed wing cannot climb on the spot: its blocked legs are repaired by raising the altitude
profile of the waypoints around them within the climb gradient v_ver/v (never above Z_max);
a fixed-wing leg into a no-fly zone gets a Dubins detour around the zone
(:func:`_dubins_detour`, then a circle about it, :func:`_circle_detour`) or new pass headings
at the vantage points either side (:func:`_reheaded_detour`), each checked leg by leg; when
none clears, the tour is INFEASIBLE, which the pipeline reports (exit 3) rather than writes.
(The DTSPN search already avoids most such legs: fixed-wing planners get the keep-out,
:mod:`..tours.fixedwing.keep_out`, when no-fly zones exist.)

Margins: the sampling step is at most :data:`SAMPLE_STEP_M` = the margin, so any corridor
point is within margin/2 of a checked sample; the planner therefore never relies on the
certificate to find what it missed, and the certificate (exact) confirms with room to spare.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Optional, Sequence

import numpy as np
import shapely
import shapely.ops
from shapely.ops import unary_union

from ...models import FixedWing, Limits, Multirotor, Vehicle
from ...terrain.dem import Dem
from ...terrain.checks import PATH_MARGIN_M
from ...terrain.model import Terrain
from .certificate import corridor_half_width_m, terrain_piece_m
from ..types import FleetPlan, PlannerStatus, Tour, TourWaypoint

#: extra clearance (m) the planner keeps beyond what the certificate requires
PLANNER_MARGIN_M = PATH_MARGIN_M
#: sampling step (m) along legs in the planner's own check
SAMPLE_STEP_M = PATH_MARGIN_M
#: corners per quarter circle of the buffered keep-out polygons (graph size vs. path length)
_GRAPH_QUAD_SEGS = 2
#: how far (m) beyond a blocked leg's box the visibility graph looks for polygons
_GRAPH_WINDOW_M = 400.0
#: wider berths (m) tried for a multirotor's detours round corners, besides the least one: a
#: turn on an arc of radius R is flown at up to √(a_hor·R), so a slightly longer detour on
#: wider arcs is often quicker than one that hugs the keep-out and brakes at every corner
WRAP_RADII_M = (6.0, 10.0, 16.0)
#: corners per quarter circle of those wider berths (each a shaping waypoint)
_WRAP_QUAD_SEGS = 4
#: a detour may replace the stretch of the tour from up to this many shaping waypoints (and
#: at most DETOUR_WINDOW_M of path) before a blocked leg to as many after it: joining the
#: curve further away turns less sharply where it leaves and rejoins it
DETOUR_WINDOW_WAYPOINTS = 8
DETOUR_WINDOW_M = 80.0
#: sample spacing (m) of a detour spliced into a planner's path. A loop to be shared is
#: resampled by its own timing at loop length / 3000, which would cut 1 m steps into kinks
#: the velocity profile brakes for (3.6 s a lap on urban-block at 60 m): its repair passes
#: a finer spacing (``repair_tour(detour_sample_m=fleet.loop_sample_step_m(tour))``)
DETOUR_SAMPLE_M = 1.0
#: path (m) either side of a detour window over which candidate detours are timed
_CONTEXT_M = 60.0


@dataclass(frozen=True)
class RepairReport:
    """What the repair did to one tour."""

    legs_checked: int = 0
    climbs: int = 0
    detours: int = 0
    raised_waypoints: int = 0
    moved_waypoints: int = 0
    dropped_waypoints: int = 0
    replaced_waypoints: int = 0   # shaping waypoints a wider detour window replaced
    added_time_s: float = 0.0
    unrepaired: tuple = ()        # human-readable, one per leg that stayed unsafe

    def as_dict(self) -> dict:
        return {"legs_checked": self.legs_checked, "climbs": self.climbs,
                "detours": self.detours, "raised_waypoints": self.raised_waypoints,
                "moved_waypoints": self.moved_waypoints,
                "dropped_waypoints": self.dropped_waypoints,
                "replaced_waypoints": self.replaced_waypoints,
                "added_time_s": round(self.added_time_s, 3),
                "unrepaired": list(self.unrepaired)}


@dataclass(frozen=True, eq=False)
class KeepOut:
    """The planner's view of what a leg must avoid (local frame, z AMSL)."""

    terrain: Terrain
    limits: Limits
    w_m: float
    c2_m: float
    margin_m: float
    footprints: tuple
    tops_amsl_m: np.ndarray
    obstacle_tree: object
    no_fly: tuple
    no_fly_tree: object
    dem: Optional[Dem]
    #: buffered keep-out polygons by (kind, index, radius, corners): the candidates of every
    #: blocked leg buffer the same few footprints again and again
    buffered: dict = field(default_factory=dict, repr=False)

    def buffer(self, kind: str, k: int, radius_m: float, quad_segs: int):
        """Footprint (``kind`` "obstacle") or no-fly zone ``k`` buffered by ``radius_m``."""
        key = (kind, int(k), float(radius_m), int(quad_segs))
        got = self.buffered.get(key)
        if got is None:
            geom = self.footprints[k] if kind == "obstacle" else self.no_fly[k]
            got = self.buffered[key] = geom.buffer(radius_m, quad_segs=quad_segs)
        return got

    @classmethod
    def build(cls, terrain: Terrain, vehicle: Vehicle, limits: Limits,
              margin_m: float = PLANNER_MARGIN_M) -> "KeepOut":
        w = corridor_half_width_m(vehicle, limits)
        dem = terrain.elevation if isinstance(terrain.elevation, Dem) else None
        fps = tuple(ob.footprint for ob in terrain.obstacles)
        tops = []
        for ob in terrain.obstacles:
            if dem is None:
                ground = float(terrain.ground_amsl(*ob.footprint.representative_point().coords[0]))
                if terrain.elevation is not None:
                    c = np.asarray(ob.footprint.exterior.coords)
                    ground = float(np.max(terrain.ground_amsl(c[:, 0], c[:, 1])))
            else:
                ground = dem.max_within_m(*ob.footprint.centroid.coords[0],
                                          _half_diagonal(ob.footprint))
            tops.append(ground + ob.height_m)
        return cls(terrain=terrain, limits=limits, w_m=w, c2_m=float(limits.clearance_m),
                   margin_m=margin_m, footprints=fps, tops_amsl_m=np.array(tops, float),
                   obstacle_tree=shapely.STRtree(fps) if fps else None,
                   no_fly=tuple(terrain.no_fly),
                   no_fly_tree=shapely.STRtree(list(terrain.no_fly)) if terrain.no_fly else None,
                   dem=dem)

    # -- ground ---------------------------------------------------------------------------
    def ground_amsl(self, x, y) -> np.ndarray:
        return self.terrain.ground_amsl(x, y)

    def corridor_ground_max(self, x, y) -> np.ndarray:
        """Upper bound (m AMSL) of the ground within w + step of each (x, y)."""
        x = np.asarray(x, float)
        y = np.asarray(y, float)
        if self.dem is None:
            if self.terrain.elevation is None:
                return np.full(x.shape, self.terrain.ground_amsl_m)
            r = self.w_m + SAMPLE_STEP_M
            offs = [(0, 0), (r, 0), (-r, 0), (0, r), (0, -r)]
            return np.max([self.ground_amsl(x + a, y + b) for a, b in offs], axis=0)
        return self.dem.max_within_many_m(x, y, terrain_reach_m(self.w_m, self.dem.res_m))


def terrain_reach_m(w_m: float, res_m: float) -> float:
    """Half-side (m) of the square around a sample whose DEM cells bound the ground the
    planner keeps c2 above: w + one certificate piece + one sample step, so every box the
    certificate judges a piece by lies inside the squares of the samples on that piece
    (the planner is never less strict than the certificate)."""
    return w_m + terrain_piece_m(res_m, w_m) + SAMPLE_STEP_M


def _half_diagonal(poly) -> float:
    xmin, ymin, xmax, ymax = poly.bounds
    return 0.5 * math.hypot(xmax - xmin, ymax - ymin)


# --------------------------------------------------------------------------- checking legs

@dataclass(frozen=True)
class LegBlock:
    """Why a leg a→b is unsafe: blocking obstacle indices, no-fly zones, terrain need."""

    obstacles: tuple = ()
    no_fly: tuple = ()
    terrain: bool = False
    needed_amsl_m: float = -math.inf   # altitude that clears the obstacles and ground on it
    t_range: tuple = (0.0, 1.0)        # first and last unsafe parameter on a→b (obstacles, ground)

    @property
    def blocked(self) -> bool:
        return bool(self.obstacles or self.no_fly or self.terrain)


def _samples(a, b) -> np.ndarray:
    L = max(float(np.hypot(*(b[:2] - a[:2]))), abs(float(b[2] - a[2])))
    n = max(2, int(math.ceil(L / SAMPLE_STEP_M)) + 1)
    t = np.linspace(0.0, 1.0, n)
    return a[None, :] + (b - a)[None, :] * t[:, None]


def _samples_many(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_samples` of every leg A[i] → B[i], stacked, and how many each leg has (the
    same points: t = j·(1/(n − 1)) with the last t exactly 1, as ``np.linspace`` makes)."""
    L = np.maximum(np.hypot(B[:, 0] - A[:, 0], B[:, 1] - A[:, 1]), np.abs(B[:, 2] - A[:, 2]))
    n = np.maximum(2, np.ceil(L / SAMPLE_STEP_M).astype(np.int64) + 1)
    leg = np.repeat(np.arange(len(A)), n)
    j = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
    t = j * np.repeat(1.0 / (n - 1), n)
    t[np.cumsum(n) - 1] = 1.0
    return A[leg] + (B - A)[leg] * t[:, None], n


def check_leg(a: np.ndarray, b: np.ndarray, ko: KeepOut, *, terrain_check: bool = True
              ) -> LegBlock:
    """The planner's own check of the straight leg a→b (x, y, z AMSL).

    Sampled every ≤ :data:`SAMPLE_STEP_M` (= the margin). A point q between samples s_i and
    s_i+1 is within one step of both and no lower than the lower of them, so the piece is
    judged unsafe for an obstacle when both samples are within c2 + w + margin of its
    footprint and the lower one is below top + c2; for the ground, when the lower sample is
    less than c2 above the highest ground within w + step/2 of either sample.
    """
    tol = 1e-6
    if ko.obstacle_tree is None and ko.no_fly_tree is None and ko.dem is None \
            and ko.terrain.elevation is None:
        # open flat ground: nothing but the ground (g0 everywhere), and a straight leg's
        # samples are no lower than its lower end (to rounding, ≪ tol): the check below
        # would find every piece safe; its samples are only needed when one is low
        floor = float(ko.terrain.ground_amsl_m) + ko.c2_m
        if not terrain_check:
            return LegBlock()
        if min(float(a[2]), float(b[2])) >= floor - 0.5 * tol:
            return LegBlock(needed_amsl_m=floor)
    p = _samples(a, b)
    seg = shapely.LineString([a[:2], b[:2]]) if np.hypot(*(b[:2] - a[:2])) > 1e-9 \
        else shapely.Point(a[:2])
    xy = shapely.points(p[:, :2])
    z_lo = np.minimum(p[:-1, 2], p[1:, 2])
    obst, nofly = [], []
    need = -math.inf
    unsafe = np.zeros(len(p) - 1, bool)
    reach = ko.c2_m + ko.w_m + ko.margin_m
    if ko.obstacle_tree is not None:
        for k in ko.obstacle_tree.query(seg, predicate="dwithin", distance=reach):
            near = shapely.distance(xy, ko.footprints[k]) < reach
            near = near[:-1] & near[1:]
            floor = ko.tops_amsl_m[k] + ko.c2_m
            if np.any(near):
                need = max(need, floor)
                low = near & (z_lo < floor - tol)
                if np.any(low):
                    obst.append(int(k))
                    unsafe |= low
    if ko.no_fly_tree is not None:
        for k in ko.no_fly_tree.query(seg, predicate="dwithin", distance=ko.w_m + ko.margin_m):
            if np.any(shapely.distance(xy, ko.no_fly[k]) < ko.w_m + ko.margin_m):
                nofly.append(int(k))
    bad_ground = False
    if terrain_check:
        g = ko.corridor_ground_max(p[:, 0], p[:, 1])
        g = np.maximum(g[:-1], g[1:]) + ko.c2_m
        need = max(need, float(g.max()))
        low = z_lo < g - tol
        bad_ground = bool(np.any(low))
        unsafe |= low
    t_range = (0.0, 1.0)
    if np.any(unsafe):
        idx = np.flatnonzero(unsafe)
        n = len(p) - 1
        t_range = (idx[0] / n, (idx[-1] + 1) / n)
    return LegBlock(tuple(obst), tuple(nofly), bad_ground, need, t_range)


def legs_blocked(starts: np.ndarray, ends: np.ndarray, ko: KeepOut, *,
                 terrain_check: bool = True) -> np.ndarray:
    """``check_leg(a, b, ko).blocked`` for every leg starts[i] → ends[i] (x, y, z AMSL), in
    one pass: the same samples, the same distances and the same ground bounds, computed
    for all legs together (one tree query per keep-out kind, one ground query), so a tour
    of thousands of legs is checked without a Python-level check per leg."""
    A = np.asarray(starts, float).reshape(-1, 3)
    B = np.asarray(ends, float).reshape(-1, 3)
    m = len(A)
    blocked = np.zeros(m, bool)
    if m == 0:
        return blocked
    P, counts = _samples_many(A, B)
    leg = np.repeat(np.arange(m), counts)
    first = np.cumsum(counts) - counts
    piece_leg = leg[:-1]
    in_leg = leg[:-1] == leg[1:]              # piece i joins samples i, i+1 of one leg
    z_lo = np.minimum(P[:-1, 2], P[1:, 2])
    tol = 1e-6
    flat = np.hypot(B[:, 0] - A[:, 0], B[:, 1] - A[:, 1]) <= 1e-9
    geoms = np.where(flat, shapely.points(A[:, :2]),
                     shapely.linestrings(np.stack([A[:, :2], B[:, :2]], axis=1)))
    xy = shapely.points(P[:, :2])

    def pairs(tree, distance):
        qi, qk = tree.query(geoms, predicate="dwithin", distance=distance)
        for k in np.unique(qk):
            legs = qi[qk == k]
            n = counts[legs]   # the samples of those legs
            yield int(k), np.repeat(first[legs] - np.cumsum(n) + n, n) + np.arange(n.sum())

    if ko.obstacle_tree is not None:
        reach = ko.c2_m + ko.w_m + ko.margin_m
        for k, idx in pairs(ko.obstacle_tree, reach):
            near = np.zeros(len(P), bool)
            near[idx] = shapely.distance(xy[idx], ko.footprints[k]) < reach
            low = near[:-1] & near[1:] & in_leg & (z_lo < ko.tops_amsl_m[k] + ko.c2_m - tol)
            blocked[piece_leg[low]] = True
    if ko.no_fly_tree is not None:
        reach = ko.w_m + ko.margin_m
        for k, idx in pairs(ko.no_fly_tree, reach):
            blocked[leg[idx[shapely.distance(xy[idx], ko.no_fly[k]) < reach]]] = True
    if terrain_check:
        g = ko.corridor_ground_max(P[:, 0], P[:, 1])
        g = np.maximum(g[:-1], g[1:]) + ko.c2_m
        blocked[piece_leg[in_leg & (z_lo < g - tol)]] = True
    return blocked


# --------------------------------------------------------------------------- detours

def _leg_time_s(p, q, vehicle: Vehicle) -> float:
    if isinstance(vehicle, Multirotor):
        from ..tours.multirotor.velocity import straight_leg_time_s
        return straight_leg_time_s(p, q, vehicle)
    return float(np.linalg.norm(np.asarray(q) - np.asarray(p)) / vehicle.cruise_speed_m_s)


def _chain_time_s(chain: Sequence[np.ndarray], vehicle: Vehicle,
                  corner_radius_m: float = 2.0) -> float:
    """Time (s) to fly the polyline ``chain`` from rest to rest. A multirotor flies through
    its interior corners (an autopilot does not stop at a shaping waypoint): each corner is
    rounded by a quadratic curve cut back ≤ ``corner_radius_m`` (the acceptance sphere) along
    its legs, and the whole is timed by the velocity model (:func:`.velocity.speed_profile`).
    A fixed wing: length over airspeed."""
    pts = [np.asarray(p, float) for p in chain]
    if not isinstance(vehicle, Multirotor):
        return sum(_leg_time_s(p, q, vehicle) for p, q in zip(pts[:-1], pts[1:]))
    if len(pts) == 2:
        return _leg_time_s(pts[0], pts[1], vehicle)
    from ..tours.multirotor.velocity import speed_profile

    return float(speed_profile(rounded_polyline(pts, corner_radius_m), vehicle).time_s)


def rounded_polyline(chain: Sequence[np.ndarray], corner_radius_m: float,
                     step_m: float = 1.0) -> np.ndarray:
    """The polyline ``chain`` sampled every ≤ ``step_m`` with each interior corner replaced by
    a quadratic curve (how a multirotor flies through a waypoint's acceptance sphere of
    radius r = ``corner_radius_m``): cut back l along both legs, where the curve's apex,
    l·sin(θ/2)/2 from the corner (θ the turn), passes within r/2 of it — the corner rule of
    :func:`~..flight_time.corner_pass_speed_m_s` and of the simulator — and l ≤ 0.4 of
    either leg. A gentle kink is so rounded over most of its legs, a sharp one within ~r."""
    pts = [np.asarray(p, float) for p in chain]
    out = [pts[0]]
    for k in range(1, len(pts) - 1):
        a, v, b = pts[k - 1], pts[k], pts[k + 1]
        la, lb = np.linalg.norm(v - a), np.linalg.norm(b - v)
        if la <= 1e-9 or lb <= 1e-9:
            out.append(v)
            continue
        cos_t = float(np.dot(v - a, b - v)) / (la * lb)
        half_sin = math.sqrt(max(0.0, 0.5 * (1.0 - max(-1.0, min(1.0, cos_t)))))  # sin(θ/2)
        r = min(corner_radius_m / max(half_sin, 1e-9), 0.4 * la, 0.4 * lb)
        if r <= 1e-6:
            out.append(v)
            continue
        p0 = v + (a - v) * (r / la)
        p1 = v + (b - v) * (r / lb)
        # sampled as finely as the straight parts, so that finite differences see the
        # curve's own curvature (not spikes at the vertices of a coarse chord polygon)
        t = np.linspace(0.0, 1.0, max(9, int(math.ceil(2.0 * r / step_m)) + 1))[:, None]
        out.extend((1 - t) ** 2 * p0 + 2 * (1 - t) * t * v + t ** 2 * p1)
    out.append(pts[-1])
    path = _densified(np.vstack(out), step_m)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-9])
    return path[keep]


def _chain_safe(chain, ko: KeepOut) -> bool:
    pts = np.asarray(chain, float)
    return not bool(legs_blocked(pts[:-1], pts[1:], ko).any())


def _under_ceiling(chain, ko: KeepOut) -> bool:
    """Every point of the chain at most Z_max above the ground beneath (sampled)."""
    zmax = ko.limits.max_alt_m + 1e-6
    pts = np.asarray(chain, float)
    s, _ = _samples_many(pts[:-1], pts[1:])
    return not bool(np.any(s[:, 2] - ko.ground_amsl(s[:, 0], s[:, 1]) > zmax))


def _around_2d(a_xy, b_xy, polygons) -> Optional[list[np.ndarray]]:
    """A short 2-D path a→b outside ``polygons``: the shortest path (visibility graph) round
    the polygons that the straight line a→b meets, then round those and every polygon that
    path meets, and so on until it meets no other (a graph over every polygon nearby is
    quadratic in their corners); None if a or b is inside one or they are not connected."""
    if not polygons:
        return [np.asarray(a_xy), np.asarray(b_xy)]
    inner = [p.buffer(-1e-3) for p in polygons]
    tree = shapely.STRtree(inner)
    line = shapely.LineString([a_xy, b_xy])
    use = set(int(k) for k in tree.query(line, predicate="intersects"))
    while True:
        path = _around_2d_all(a_xy, b_xy, [polygons[k] for k in sorted(use)])
        if path is None or len(path) < 2:
            return path
        more = set(int(k) for k in tree.query(shapely.LineString(path), predicate="intersects"))
        if more <= use:
            return path
        use |= more


def _around_2d_all(a_xy, b_xy, polygons) -> Optional[list[np.ndarray]]:
    """Shortest 2-D path a→b outside ``polygons`` (visibility graph over their corners);
    None if a or b is inside one or they are not connected."""
    from scipy.sparse import csr_matrix  # here, not at the top: ~0.3 s of start-up
    from scipy.sparse.csgraph import dijkstra
    if not polygons:
        return [np.asarray(a_xy), np.asarray(b_xy)]
    blocked = unary_union(polygons)
    inner = blocked.buffer(-1e-3)
    shapely.prepare(inner)

    def escape(p):
        """p itself if outside the buffered polygons, else the nearest point just outside
        (a waypoint may sit inside the berth the detour keeps; the step out is checked)."""
        p = np.asarray(p, float)
        if not inner.intersects(shapely.Point(p)):
            return p, None
        q = np.asarray(shapely.ops.nearest_points(blocked.boundary, shapely.Point(p))[0]
                       .coords[0])
        d = q - p
        q = q + d / (np.linalg.norm(d) or 1.0) * 1e-2
        return (q, p) if not inner.intersects(shapely.Point(q)) else (None, p)

    a_out, a_in = escape(a_xy)
    b_out, b_in = escape(b_xy)
    if a_out is None or b_out is None:
        return None
    if a_in is not None or b_in is not None:
        mid = _around_2d(a_out, b_out, polygons)
        if mid is None:
            return None
        return ([a_in] if a_in is not None else []) + mid + ([b_in] if b_in is not None else [])
    nodes = [np.asarray(a_xy, float), np.asarray(b_xy, float)]
    for g in getattr(blocked, "geoms", [blocked]):
        for ring in [g.exterior, *g.interiors]:
            nodes.extend(np.asarray(ring.coords)[:-1, :2])
    P = np.vstack(nodes)
    n = len(P)
    ii, jj = np.triu_indices(n, 1)
    lines = shapely.linestrings(np.stack([P[ii], P[jj]], axis=1))
    free = ~shapely.intersects(inner, lines)   # the prepared geometry first: ~6x quicker
    ii, jj = ii[free], jj[free]
    w = np.hypot(*(P[ii] - P[jj]).T)
    graph = csr_matrix((np.concatenate([w, w]), (np.concatenate([ii, jj]),
                                                 np.concatenate([jj, ii]))), shape=(n, n))
    dist, pred = dijkstra(graph, indices=0, return_predecessors=True)
    if not math.isfinite(dist[1]):
        return None
    path = [1]
    while path[-1] != 0:
        path.append(int(pred[path[-1]]))
    return [P[k] for k in reversed(path)]


def _keep_out_polygons(a, b, ko: KeepOut, floor_amsl_m: float, wrap_m: float = 0.0) -> list:
    """Buffered footprints of the obstacles that block at ``floor_amsl_m`` and the no-fly
    zones, near the leg a→b. With ``wrap_m`` every berth is at least that wide and its corners
    finer (:data:`_WRAP_QUAD_SEGS`): a detour round them turns on arcs of that radius."""
    xmin, ymin = np.minimum(a[:2], b[:2]) - _GRAPH_WINDOW_M
    xmax, ymax = np.maximum(a[:2], b[:2]) + _GRAPH_WINDOW_M
    window = shapely.box(xmin, ymin, xmax, ymax)
    quad = _GRAPH_QUAD_SEGS if wrap_m <= 0 else _WRAP_QUAD_SEGS
    circ = 1.0 / math.cos(math.pi / (4 * quad))
    polys = []
    if ko.obstacle_tree is not None:
        r = max(ko.c2_m + ko.w_m + 2 * ko.margin_m, wrap_m) * circ
        for k in ko.obstacle_tree.query(window):
            if ko.tops_amsl_m[k] + ko.c2_m + ko.margin_m > floor_amsl_m:
                polys.append(ko.buffer("obstacle", k, r, quad))
    if ko.no_fly_tree is not None:
        r = max(ko.w_m + 2 * ko.margin_m, wrap_m) * circ
        for k in ko.no_fly_tree.query(window):
            polys.append(ko.buffer("no_fly", k, r, quad))
    return polys


def _around_chain(a, b, ko: KeepOut, z_amsl_m: Optional[float] = None, wrap_m: float = 0.0):
    """Detour a→b around what blocks; altitude linear a→b, or flat at ``z_amsl_m`` (then with
    a vertical climb at a and descent at b); berths at least ``wrap_m`` wide."""
    floor = min(a[2], b[2]) if z_amsl_m is None else z_amsl_m
    xy = _around_2d(a[:2], b[:2], _keep_out_polygons(a, b, ko, floor, wrap_m))
    if xy is None:
        return None
    if z_amsl_m is None:
        s = np.concatenate([[0.0], np.cumsum([np.hypot(*(q - p)) for p, q in zip(xy[:-1], xy[1:])])])
        f = s / s[-1] if s[-1] > 0 else np.zeros_like(s)
        return [np.array([p[0], p[1], a[2] + (b[2] - a[2]) * t]) for p, t in zip(xy, f)]
    mid = [np.array([p[0], p[1], z_amsl_m]) for p in xy]
    return _dedupe([a, *mid, b])


def _dedupe(chain):
    out = [chain[0]]
    for p in chain[1:]:
        if np.linalg.norm(p - out[-1]) > 1e-6:
            out.append(p)
    return out


def _climb_shapes(a: np.ndarray, b: np.ndarray, block: "LegBlock", H: float) -> list:
    """The two climbs over what blocks the leg a → b, to altitude ``H`` (m AMSL): ramped up
    where the leg first becomes unsafe and down after it last is, and straight up at a,
    across, straight down at b. Both only ever go higher than the leg, so what was safe
    stays safe."""
    t0, t1 = block.t_range
    p0 = a + (b - a) * t0
    p1 = a + (b - a) * t1
    ramp = _dedupe([a, np.array([p0[0], p0[1], max(p0[2], H)]),
                    np.array([p1[0], p1[1], max(p1[2], H)]), b])
    box_climb = _dedupe([a, np.array([a[0], a[1], max(a[2], H)]),
                         np.array([b[0], b[1], max(b[2], H)]), b])
    return [ramp, box_climb]


def safe_chain(a: np.ndarray, b: np.ndarray, ko: KeepOut, vehicle: Vehicle,
               block: Optional[LegBlock] = None) -> tuple[Optional[list], str]:
    """The quickest safe replacement a → … → b of a blocked multirotor leg, and its kind
    (``climb``, ``around``, ``climb+around``); (None, reason) if there is none."""
    block = block or check_leg(a, b, ko)
    if not block.blocked:
        return [a, b], "straight"
    options = _detour_shapes(a, b, ko, block, wider_berths=False)
    best, best_t, kind = None, math.inf, "none"
    for name, chain in options:
        if not (_under_ceiling(chain, ko) and _chain_safe(chain, ko)):
            continue
        t = _chain_time_s(chain, vehicle, ko.limits.delta_m)
        if t < best_t:
            best, best_t, kind = chain, t, name
    if best is None:
        return None, "no safe detour around " + _what(block)
    return best, kind


# --------------------------------------------------------------------------- tours

def _amsl(ko: KeepOut, w: TourWaypoint) -> np.ndarray:
    return np.array([w.x_m, w.y_m, w.alt_m + float(ko.ground_amsl(w.x_m, w.y_m))])


def _amsl_many(ko: KeepOut, wps: Sequence[TourWaypoint]) -> np.ndarray:
    """:func:`_amsl` of every waypoint (n, 3), the ground queried once for all."""
    if not wps:
        return np.zeros((0, 3))
    xya = np.array([[w.x_m, w.y_m, w.alt_m] for w in wps], float)
    g = np.asarray(ko.ground_amsl(xya[:, 0], xya[:, 1]), float)
    return np.column_stack([xya[:, 0], xya[:, 1], xya[:, 2] + np.broadcast_to(g, len(xya))])


def _shaping_waypoint(ko: KeepOut, p: np.ndarray) -> TourWaypoint:
    return TourWaypoint(x_m=float(p[0]), y_m=float(p[1]),
                        alt_m=float(p[2] - float(ko.ground_amsl(p[0], p[1]))))


def _path_indices(path: np.ndarray, pts: np.ndarray, chunk: int = 256) -> list[int]:
    """Index of each point on the path (the first nearest sample, searched forward).

    The planners' waypoints lie on their sampled paths, so the search usually ends in the
    first chunk with an exact hit (no later sample can come first); otherwise the whole rest
    is searched, as a plain argmin would (same answer either way)."""
    out, start = [], 0
    n = len(path)
    for p in pts:
        head = min(n, start + chunk)
        d = np.einsum("ij,ij->i", path[start:head] - p, path[start:head] - p)
        k = int(np.argmin(d))
        if d[k] > 0.0 and head < n:
            d = np.einsum("ij,ij->i", path[start:] - p, path[start:] - p)
            k = int(np.argmin(d))
        start += k
        out.append(start)
    return out


def repair_tour(tour: Tour, home_xy_m, ko: KeepOut, vehicle: Vehicle,
                vantage_points_m: Optional[np.ndarray] = None, *,
                detour_sample_m: float = DETOUR_SAMPLE_M) -> tuple[Tour, RepairReport]:
    """Make every leg of ``tour`` safe (take-off point → waypoints → straight home at the last
    altitude); see the module docstring. The tour is returned unchanged when all its legs are
    safe already.

    Waypoints that are themselves unsafe are mended first: a vantage waypoint that a tour
    planner moved within δ of its vantage point (into a roof's clearance, say) goes back to
    the vantage point itself (``vantage_points_m`` (n, 3): x, y, alt AGL; safe by the vantage
    envelope), and a shaping point is dropped.

    ``detour_sample_m``: sample spacing (m) of the detours spliced into the path, the same
    when they are chosen and when they are spliced in. A loop to be shared passes the
    spacing its own timing resamples at (:func:`..fleet.loop_sample_step_m`), so that the
    detours chosen are timed as the loop will be and not redrawn coarser than they were timed.
    """
    wps = list(tour.waypoints)
    if not wps:
        return tour, RepairReport()
    if isinstance(vehicle, FixedWing):
        return _repair_fixed_wing(tour, home_xy_m, ko, vehicle)
    slot = tour.loop_slot
    hold = None if slot is None else slot.hold_at_waypoint_index
    unrepaired: list[str] = []
    kept: list[tuple[int, TourWaypoint]] = []     # (original index, waypoint)
    moved = dropped = 0
    at = _amsl_many(ko, wps)
    self_blocked = legs_blocked(at, at, ko)
    for k, w in enumerate(wps):
        if not self_blocked[k]:
            kept.append((k, w))
            continue
        if w.vantage_index is not None and vantage_points_m is not None:
            v = vantage_points_m[w.vantage_index]
            fixed = replace(w, x_m=float(v[0]), y_m=float(v[1]), alt_m=float(v[2]))
            q = _amsl(ko, fixed)
            if not check_leg(q, q, ko).blocked:
                kept.append((k, fixed))
                moved += 1
                continue
        if w.vantage_index is None and k != hold:
            dropped += 1
            continue
        kept.append((k, w))
        unrepaired.append(f"waypoint {k} (vantage point {w.vantage_index}) is itself unsafe")
    pts = list(_amsl_many(ko, [w for _, w in kept]))
    hx, hy = home_xy_m
    take_off = np.array([hx, hy, pts[0][2] - float(ko.ground_amsl(*pts[0][:2]))
                         + float(ko.ground_amsl(hx, hy))])
    # RTL flies straight home at the altitude it has (it only climbs, never descends)
    home_end = np.array([hx, hy, pts[-1][2]])
    # ending lower than the ground at home (a tour that ends in a valley): the return goes
    # to a waypoint over home at the take-off altitude instead, and RTL descends from there
    over_home = bool(check_leg(home_end, home_end, ko).blocked)
    if over_home:
        home_end = np.array([hx, hy, max(pts[-1][2], take_off[2])])
    chain = [take_off, *pts, home_end]
    n_chain = len(chain)
    lap = None if slot is None else slot.lap_waypoint_range
    fixed_orig = {hold} | (set(lap) if lap is not None else set())

    def movable(j: int) -> bool:
        """Chain point j may be left out of a detour window: a shaping waypoint (not the
        take-off point, a vantage waypoint, the hold or a lap boundary, or the end)."""
        if j <= 0 or j >= n_chain - 1:
            return False
        k, w = kept[j - 1]
        return w.vantage_index is None and k not in fixed_orig

    path0 = np.asarray(tour.path_m, float)
    bounds = None   # path sample of each chain point: found when a leg needs them

    def chain_bounds() -> list[int]:
        nonlocal bounds
        if bounds is None:
            bounds = [0, *_path_indices(path0, np.array([[w.x_m, w.y_m, w.alt_m]
                                                         for _, w in kept])), len(path0) - 1]
        return bounds
    prof0 = None
    climbs = detours = 0
    replaced: dict[tuple[int, int], list] = {}    # (s, e) chain window -> new points between
    last_end = 0
    k = 0
    chain_m = np.array(chain)
    maybe = legs_blocked(chain_m[:-1], chain_m[1:], ko)   # the same test, every leg at once
    while k < n_chain - 1:
        a, b = chain[k], chain[k + 1]
        if not maybe[k]:
            k += 1
            continue
        block = check_leg(a, b, ko)
        if not block.blocked:
            k += 1
            continue
        if prof0 is None:
            from ..tours.multirotor.velocity import speed_profile
            prof0 = speed_profile(path0, vehicle)
        best = _best_detour(chain, k, last_end, movable, chain_bounds(), path0, prof0, ko,
                            vehicle, block, detour_sample_m)
        if best is None:
            _, why = safe_chain(a, b, ko, vehicle, block)
            unrepaired.append(_leg_name(k, n_chain) + ": " + why)
            k += 1
            continue
        (s, e), mid, kind = best
        replaced[(s, e)] = mid
        climbs += kind.startswith("climb")
        detours += kind.endswith("around")
        last_end = e
        k = e
    if over_home:   # end over home: the RTL from there is vertical
        last = next(((s, e) for (s, e) in replaced if e == n_chain - 1), None)
        if last is None:
            replaced[(n_chain - 2, n_chain - 1)] = [home_end]
            climbs += 1
        elif replaced[last]:
            replaced[last] = [*replaced[last], home_end]
    dropped_in = {j for (s, e) in replaced for j in range(s + 1, e)}
    if not replaced and not unrepaired and not moved and not dropped:
        return tour, RepairReport(legs_checked=len(wps) + 1)
    added = 0.0
    path = _splice_windows(path0, chain_bounds(), replaced, ko, detour_sample_m)
    if replaced:
        # the detours' cost under the velocity model, on the same footing as the tour's
        # own time: the spliced path against the planner's path, both from rest to rest
        from ..tours.multirotor.velocity import speed_profile
        # (both resampled to ≤ 1 m steps: a planner's coarse polyline path is otherwise
        # timed as if its corners were not there, and its splice as if they were)
        added = max(speed_profile(_resampled(path), vehicle).time_s
                    - speed_profile(_resampled(path0), vehicle).time_s, 0.0)
    report = RepairReport(legs_checked=len(wps) + 1, climbs=climbs, detours=detours,
                          moved_waypoints=moved, dropped_waypoints=dropped,
                          replaced_waypoints=len(dropped_in),
                          added_time_s=added, unrepaired=tuple(unrepaired))
    # chain point j ≥ 1 is kept waypoint j − 1; a window's new points go before its end
    before_point = {e: mid for (s, e), mid in replaced.items()}
    new_wps: list[TourWaypoint] = []
    index_map = {}
    for j, (k, w) in enumerate(kept, start=1):
        new_wps.extend(_shaping_waypoint(ko, p) for p in before_point.get(j, []))
        if j in dropped_in:
            continue
        index_map[k] = len(new_wps)
        new_wps.append(w)
    new_wps.extend(_shaping_waypoint(ko, p) for p in before_point.get(n_chain - 1, []))
    notes = dict(tour.notes)
    if slot is not None:
        lap = slot.lap_waypoint_range
        slot = replace(
            slot, hold_at_waypoint_index=None if hold is None else index_map[int(hold)],
            lap_waypoint_range=None if lap is None else
            (_first_kept_at_or_after(index_map, lap[0], len(new_wps)),
             _first_kept_at_or_after(index_map, lap[1], len(new_wps))))
    notes.pop("path_t_s", None)
    notes.pop("path_speed_m_s", None)
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    status = tour.status if not unrepaired else PlannerStatus.INFEASIBLE
    return replace(tour, waypoints=new_wps, path_m=path, length_m=length,
                   time_s=tour.time_s + added, status=status, notes=notes, loop_slot=slot,
                   path_repair=report.as_dict()), report


def _back_by(path: np.ndarray, i: int, dist_m: float, lo: int = 0,
             hi: Optional[int] = None) -> int:
    """Index of the sample ``dist_m`` of arc length before (negative: after) sample i,
    within [lo, hi]."""
    hi = len(path) - 1 if hi is None else hi
    target = abs(dist_m)
    if not (lo < i < hi and target > 0.0):
        return i
    step = -1 if dist_m > 0 else 1
    room = i - lo if step < 0 else hi - i      # steps until k reaches the bound
    k, s, chunk = i, 0.0, 64
    while room > 0:   # the arc summed step by step as a walk would, a chunk at a time
        n = min(chunk, room)
        piece = path[k - n:k + 1][::-1] if step < 0 else path[k:k + n + 1]
        arc = np.cumsum(np.concatenate([[s], np.linalg.norm(np.diff(piece, axis=0),
                                                            axis=1)]))[1:]
        hit = np.flatnonzero(arc >= target)
        if len(hit):
            return k + step * (int(hit[0]) + 1)
        s, k, room, chunk = float(arc[-1]), k + step * n, room - n, 4 * chunk
    return k


def _splice_windows(path: np.ndarray, bounds: Sequence[int], replaced: dict,
                    ko: KeepOut, step_m: float = DETOUR_SAMPLE_M) -> np.ndarray:
    """The planner's sampled path (x, y, alt AGL) with each detour window's stretch replaced
    by its detour (corners rounded within δ): the rest of the curve, and so its timing, is
    kept. Chain point j is path sample ``bounds[j]``; window (s, e) replaces the path from
    chain point s to chain point e by the points ``replaced[(s, e)]`` (x, y, z AMSL)."""
    pieces, last = [], 0
    for (s, e) in sorted(replaced):
        i0, i1 = bounds[s], bounds[e]
        if i1 < i0:
            continue
        nxt = [bounds[s2] for (s2, _) in replaced if s2 >= e]
        a0, detour, b1 = _detour_piece(path, i0, i1, replaced[(s, e)], ko, last,
                                       min(nxt) if nxt else None, step_m=step_m)
        pieces.append(path[last:a0])
        pieces.append(detour[:-1])
        last = b1
    pieces.append(path[last:])
    return np.vstack([p for p in pieces if len(p)])


def _detour_piece(path: np.ndarray, i0: int, i1: int, mid_amsl: Sequence[np.ndarray],
                  ko: KeepOut, lo: int = 0, hi: Optional[int] = None, *,
                  step_m: float = DETOUR_SAMPLE_M):
    """(a0, the rounded detour from path[a0] to path[b1], b1): the detour's points joined to
    the path a little before sample i0 and after sample i1, so the junctions are rounded."""
    mid = [np.array([p[0], p[1], p[2] - float(ko.ground_amsl(p[0], p[1]))]) for p in mid_amsl]
    r = ko.limits.delta_m
    a0 = _back_by(path, i0, 2 * r, lo=lo)
    b1 = _back_by(path, i1, -2 * r, hi=hi)
    corners = [path[a0], path[i0], *mid, path[i1], path[b1]]
    detour = rounded_polyline([c for k, c in enumerate(corners)
                               if k == 0 or np.linalg.norm(c - corners[k - 1]) > 1e-9], r,
                              step_m=step_m)
    return a0, detour, b1


def _detour_shapes(a: np.ndarray, b: np.ndarray, ko: KeepOut, block: LegBlock, *,
                   wider_berths: bool = True) -> list:
    """Candidate replacements (kind, chain a → … → b) of the leg a→b: straight (if safe), the
    climbs, the detours round what blocks (least berth, and with ``wider_berths`` every
    :data:`WRAP_RADII_M`), and the detour at the climb altitude."""
    if not block.blocked:
        return [("straight", [a, b])]
    out = []
    H = block.needed_amsl_m + 0.05   # a little above what the check needs (rounding)
    if not block.no_fly and math.isfinite(H):
        out += [("climb", c) for c in _climb_shapes(a, b, block, H)]
    base = ko.c2_m + ko.w_m + 2 * ko.margin_m
    for wrap in (0.0, *(r for r in WRAP_RADII_M if wider_berths and r > base)):
        around = _around_chain(a, b, ko, wrap_m=wrap)
        if around is not None:
            out.append(("around", around))
    if math.isfinite(H):
        high = _around_chain(a, b, ko, z_amsl_m=max(H, a[2], b[2]))
        if high is not None:
            out.append(("climb+around", high))
    return out


def _windows(k: int, n_chain: int, last_end: int, movable, bounds, path) -> list:
    """Detour windows (s, e) ∋ leg k: the leg itself, and the leg widened over shaping
    waypoints either side (:data:`DETOUR_WINDOW_WAYPOINTS`, :data:`DETOUR_WINDOW_M`),
    never back into an earlier detour (s ≥ ``last_end``)."""
    s_arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])

    def reach(j, step):
        out = [j]
        while len(out) <= DETOUR_WINDOW_WAYPOINTS:
            q = out[-1]
            if not movable(q) or (step < 0 and q - 1 < last_end):
                break
            if abs(s_arc[bounds[q + step]] - s_arc[bounds[j]]) > DETOUR_WINDOW_M:
                break
            out.append(q + step)
        return out

    back, fwd = reach(k, -1), reach(k + 1, +1)
    wins = {(back[min(i, len(back) - 1)], fwd[min(i, len(fwd) - 1)])
            for i in range(max(len(back), len(fwd)))}
    return sorted(wins, key=lambda w: w[1] - w[0])


def _best_detour(chain, k, last_end, movable, bounds, path0, prof0, ko: KeepOut,
                 vehicle: Vehicle, block: LegBlock, step_m: float = DETOUR_SAMPLE_M):
    """The quickest safe replacement of blocked leg k of ``chain``: over every window
    (:func:`_windows`) and shape (:func:`_detour_shapes`), each spliced into the planner's
    path and timed there by the velocity model over the window and :data:`_CONTEXT_M` either
    side (entered and left at the planner's speeds), so the turns where a detour leaves and
    rejoins the tour count. ((s, e), the points between, kind), or None."""
    from ..tours.multirotor.velocity import speed_profile

    n_chain = len(chain)
    wins = _windows(k, n_chain, last_end, movable, bounds, path0)
    s_min = min(s for s, _ in wins)
    e_max = max(e for _, e in wins)
    lo = _back_by(path0, bounds[s_min], _CONTEXT_M + 2 * ko.limits.delta_m)
    hi = _back_by(path0, bounds[e_max], -(_CONTEXT_M + 2 * ko.limits.delta_m))
    best, best_t = None, math.inf
    for s, e in wins:
        a, b = chain[s], chain[e]
        blk = block if (s, e) == (k, k + 1) else check_leg(a, b, ko)
        for kind, repl in _detour_shapes(a, b, ko, blk):
            if kind != "straight" and not (_under_ceiling(repl, ko) and _chain_safe(repl, ko)):
                continue
            a0, piece, b1 = _detour_piece(path0, bounds[s], bounds[e], repl[1:-1], ko,
                                          step_m=step_m)
            local = np.vstack([p for p in (path0[lo:a0], piece[:-1], path0[b1:hi + 1])
                               if len(p)])
            t = speed_profile(local, vehicle, v_start_m_s=float(prof0.speed_m_s[lo]),
                              v_end_m_s=float(prof0.speed_m_s[hi])).time_s
            if t < best_t:
                best, best_t = ((s, e), list(repl[1:-1]), kind), t
    return best


def _densified(p: np.ndarray, step_m: float) -> np.ndarray:
    """The polyline ``p`` (k, d) with every step cut into n = max(1, ⌈length / step_m⌉)
    equal pieces: p[i] + (p[i+1] − p[i])·j/n for j = 1..n after each p[i] (vectorised; the
    same points a loop over the steps gives)."""
    p = np.asarray(p, float)
    if len(p) < 2:
        return p.copy()
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    n = np.maximum(1, np.ceil(seg / step_m).astype(np.int64))
    idx = np.repeat(np.arange(len(seg)), n)
    first = np.repeat(np.cumsum(n) - n, n)
    j = np.arange(len(idx)) - first + 1
    frac = j / np.repeat(n, n)
    return np.vstack([p[:1], p[idx] + (p[idx + 1] - p[idx]) * frac[:, None]])


def _resampled(path: np.ndarray, step_m: float = 1.0) -> np.ndarray:
    """``path`` with every step longer than ``step_m`` cut into equal pieces ≤ ``step_m``."""
    p = np.asarray(path, float)
    if len(p) < 2 or np.linalg.norm(np.diff(p, axis=0), axis=1).max() <= step_m:
        return p
    return _densified(p, step_m)


def _first_kept_at_or_after(index_map: dict, i: int, default: int) -> int:
    later = [v for k, v in index_map.items() if k >= i]
    return min(later) if later else default


def _flown_polyline(take_off, wps, home_end, ko: KeepOut, step_m: float = 1.0) -> np.ndarray:
    """What the autopilot flies, sampled every ≤ ``step_m`` (x, y, alt AGL): the take-off
    point, every waypoint, straight home."""
    corners = [take_off, *(_amsl(ko, w) for w in wps), home_end]
    out = [corners[0][None]]
    for p, q in zip(corners[:-1], corners[1:]):
        n = max(1, int(math.ceil(np.linalg.norm(q - p) / step_m)))
        out.append(p + (q - p) * (np.arange(1, n + 1) / n)[:, None])
    pts = np.vstack(out)
    pts[:, 2] -= ko.ground_amsl(pts[:, 0], pts[:, 1])
    return pts


def _leg_name(k: int, n_chain: int) -> str:
    if k == 0:
        return "leg from the take-off point to waypoint 0"
    if k == n_chain - 2:
        return f"return leg from waypoint {k - 1} home"
    return f"leg from waypoint {k - 1} to waypoint {k}"


# --------------------------------------------------------------------------- fixed wing

def _heading_at(pts: np.ndarray, k: int) -> float:
    """Direction of travel (rad) at waypoint k of a fixed-wing tour (central difference)."""
    a = pts[max(k - 1, 0), :2]
    b = pts[min(k + 1, len(pts) - 1), :2]
    d = b - a
    return float(math.atan2(d[1], d[0]))


def _clear_of_no_fly(chain: Sequence[np.ndarray], ko: KeepOut) -> bool:
    """No leg of the polyline ``chain`` (x, y, z AMSL) meets a no-fly zone's keep-out."""
    return all(not check_leg(p, q, ko, terrain_check=False).no_fly
               for p, q in zip(chain[:-1], chain[1:]))


def _dubins_detour(pts: np.ndarray, is_vantage: Sequence[bool], i0: int, i1: int,
                   ko: KeepOut, vehicle: FixedWing) -> Optional[tuple[int, int, list]]:
    """Fixed-wing detour from waypoint i0 to waypoint i1 of ``pts`` (x, y, z AMSL) around the
    no-fly zones and the footprints that block: the visibility path around them buffered by
    w + 2·margin + k·ρ (k = 0.5, 0.25, 1, 0: a wide berth first, so the Dubins paths fit), its
    corners given the bisector heading, consecutive poses joined by Dubins shortest paths
    with a waypoint at every junction and every ≤ 30° of arc (the rule of tours_fixedwing);
    altitude linear in arc length. The ends move outwards along the tour (over shaping
    waypoints only) until they are outside the buffered polygons. Returns (new i0, new i1,
    the waypoints (x, y, z AMSL) between them), or None."""
    from ..tours.fixedwing import dubins
    from ..tours.fixedwing.dubins import path_waypoints

    rho = vehicle.min_turn_radius_m
    for k in (0.5, 0.25, 1.0, 0.0):
        floor = min(pts[i0][2], pts[i1][2])
        polys = [g.buffer(k * rho, quad_segs=_GRAPH_QUAD_SEGS)
                 for g in _keep_out_polygons(pts[i0], pts[i1], ko, floor)]
        if not polys:
            return None
        blocked = unary_union(polys)
        a, b = i0, i1
        while a > 0 and not is_vantage[a] and blocked.intersects(shapely.Point(pts[a][:2])):
            a -= 1
        while b < len(pts) - 1 and not is_vantage[b] and \
                blocked.intersects(shapely.Point(pts[b][:2])):
            b += 1
        xy = _around_2d(pts[a][:2], pts[b][:2], polys)
        if xy is None:
            continue
        poses = [(float(pts[a][0]), float(pts[a][1]), _heading_at(pts, a))]
        for j in range(1, len(xy) - 1):
            d_in = xy[j] - xy[j - 1]
            d_out = xy[j + 1] - xy[j]
            u = d_in / np.linalg.norm(d_in) + d_out / np.linalg.norm(d_out)
            poses.append((float(xy[j][0]), float(xy[j][1]), float(math.atan2(u[1], u[0]))))
        poses.append((float(pts[b][0]), float(pts[b][1]), _heading_at(pts, b)))
        pts2, s_all, s0 = [], [], 0.0
        for j in range(len(poses) - 1):
            sh, s_at = path_waypoints(poses[j], poses[j + 1], rho)
            if j > 0:
                pts2.append(poses[j][:2])
                s_all.append(s0)
            pts2.extend(map(tuple, sh))
            s_all.extend((s0 + s_at).tolist())
            s0 += dubins.shortest_path(poses[j], poses[j + 1], rho).length_m
        if s0 <= 0:
            continue
        z = pts[a][2] + (pts[b][2] - pts[a][2]) * np.asarray(s_all) / s0
        chain = [pts[a]] + [np.array([x, y, zz]) for (x, y), zz in zip(pts2, z)] + [pts[b]]
        # no-fly only: obstacles and ground on the detour are cleared by raising it next
        if _clear_of_no_fly(chain, ko):
            return a, b, chain[1:-1]
    return None


#: entry and exit angles tried on a circular detour (every 15°)
_CIRCLE_ANGLES = 24


def _circle_detour(pts: np.ndarray, is_vantage: Sequence[bool], i0: int, i1: int,
                   ko: KeepOut, vehicle: FixedWing) -> Optional[tuple[int, int, list]]:
    """Fixed-wing detour from waypoint i0 to waypoint i1 around the no-fly zones the leg
    crosses, on a circle of radius R ≥ ρ about them (flyable at any R ≥ ρ; compact zones
    among buildings leave the corner detour of :func:`_dubins_detour` no room to turn): a
    Dubins path onto the circle, an arc with a waypoint every ≤ 30° (fewer where R > ρ, so
    the chord error stays within the corridor's ρ(1 − cos 15°)), a Dubins path off it. The
    shortest of both directions and every pair of 15°-spaced entry and exit angles whose
    legs clear the no-fly zones. Returns (new i0, new i1, waypoints (x, y, z AMSL)), or None."""
    from ..tours.fixedwing import dubins
    from ..tours.fixedwing.dubins import path_waypoints

    if ko.no_fly_tree is None:
        return None
    rho = vehicle.min_turn_radius_m
    seg = shapely.LineString([pts[i0][:2], pts[i1][:2]])
    berth = ko.w_m + 2 * ko.margin_m
    zones = [ko.no_fly[k].buffer(berth)
             for k in ko.no_fly_tree.query(seg, predicate="dwithin", distance=berth)]
    if not zones:
        return None
    region = unary_union(zones)
    centre = np.asarray(shapely.minimum_bounding_circle(region).centroid.coords[0])
    r0 = float(shapely.minimum_bounding_radius(region))
    angles = np.arange(_CIRCLE_ANGLES) * (2 * math.pi / _CIRCLE_ANGLES)
    chord = 1.0 - math.cos(math.radians(15.0))
    for radius in (max(rho, r0 + ko.margin_m) * f for f in (1.0, 1.3, 1.7)):
        a, b = i0, i1   # the ends move outwards (over shaping waypoints) off the circle
        while a > 0 and not is_vantage[a] and np.hypot(*(pts[a][:2] - centre)) < radius + rho:
            a -= 1
        while b < len(pts) - 1 and not is_vantage[b] and \
                np.hypot(*(pts[b][:2] - centre)) < radius + rho:
            b += 1
        pa = (float(pts[a][0]), float(pts[a][1]), _heading_at(pts, a))
        pb = (float(pts[b][0]), float(pts[b][1]), _heading_at(pts, b))
        step = min(math.radians(30.0), 2.0 * math.acos(max(-1.0, 1.0 - rho / radius * chord)))
        on = [(centre[0] + radius * math.cos(t), centre[1] + radius * math.sin(t)) for t in angles]
        options = []
        for turn in (1.0, -1.0):   # counter-clockwise, clockwise
            poses = [(x, y, float(t + turn * math.pi / 2)) for (x, y), t in zip(on, angles)]
            into = [dubins.shortest_path(pa, q, rho).length_m for q in poses]
            out_of = [dubins.shortest_path(q, pb, rho).length_m for q in poses]
            for i in range(_CIRCLE_ANGLES):
                for j in range(_CIRCLE_ANGLES):
                    sweep = ((angles[j] - angles[i]) * turn) % (2 * math.pi)
                    options.append((into[i] + radius * sweep + out_of[j], turn, i, j, sweep))
        options.sort()
        for _, turn, i, j, sweep in options[:40]:
            q_in = (on[i][0], on[i][1], float(angles[i] + turn * math.pi / 2))
            q_out = (on[j][0], on[j][1], float(angles[j] + turn * math.pi / 2))
            xy, s_at, s0 = [], [], 0.0
            for q0, q1 in ((pa, q_in), (None, None), (q_out, pb)):
                if q0 is None:   # the arc, from the entry to the exit angle
                    n = max(1, int(math.ceil(sweep / step - 1e-9)))
                    for k in range(1, n + 1):
                        t = angles[i] + turn * sweep * k / n
                        xy.append((centre[0] + radius * math.cos(t),
                                   centre[1] + radius * math.sin(t)))
                        s_at.append(s0 + radius * sweep * k / n)
                    s0 += radius * sweep
                    continue
                sh, s_sh = path_waypoints(q0, q1, rho)
                xy.extend(map(tuple, sh))
                s_at.extend((s0 + s_sh).tolist())
                s0 += dubins.shortest_path(q0, q1, rho).length_m
                if q1 is q_in:
                    xy.append(q_in[:2])
                    s_at.append(s0)
            z = pts[a][2] + (pts[b][2] - pts[a][2]) * np.asarray(s_at) / s0
            chain = [pts[a]] + [np.array([x, y, zz]) for (x, y), zz in zip(xy, z)] + [pts[b]]
            if _clear_of_no_fly(chain, ko):
                return a, b, chain[1:-1]
    return None


#: pass headings tried at the vantage waypoints either side of a blocked leg (every 15°)
_PASS_HEADINGS = 24
#: blocked legs re-headed per tour, at most
_MAX_REHEADED_DETOURS = 16
#: how many waypoints back (or on) from a re-headed vantage waypoint the detour may start
_REHEAD_REACH = 12


def _reheaded_detour(pts: np.ndarray, is_vantage: Sequence[bool], i0: int, i1: int,
                     ko: KeepOut, vehicle: FixedWing) -> Optional[tuple[int, int, list]]:
    """Fixed-wing repair of a leg i0→i1 into a no-fly zone by choosing new pass headings at
    the vantage waypoints va ≤ i0 and vb ≥ i1 nearest the leg (a tour that points at a zone
    from a vantage point close to it has no room to turn away; another heading through the
    same point may need none). Dubins paths (with waypoints at every junction and every
    ≤ 30° of arc) from a kept waypoint before va (the nearest from which some heading at va
    is reached clear of the zones) through va and vb to a kept waypoint after vb, for 15°-
    spaced headings, shortest first; the first whose legs all clear the no-fly zones.
    Returns (the kept waypoint before, the kept waypoint after, what goes between: new
    shaping points (x, y, z AMSL) and the indices va, vb of the vantage waypoints kept),
    or None."""
    from ..tours.fixedwing import dubins
    from ..tours.fixedwing.dubins import path_waypoints

    rho = vehicle.min_turn_radius_m
    va = next((k for k in range(i0, -1, -1) if is_vantage[k]), None)
    vb = next((k for k in range(i1, len(pts)) if is_vantage[k]), None)
    if va is None or vb is None or va == vb or va == 0 or vb == len(pts) - 1:
        return None
    hs = np.arange(_PASS_HEADINGS) * (2 * math.pi / _PASS_HEADINGS)

    def pose(k, h=None):
        return (float(pts[k][0]), float(pts[k][1]), _heading_at(pts, k) if h is None else h)

    def clear_piece(q0, q1, z0, z1):
        """(length, shaping points) of the Dubins path q0 → q1 if its legs clear the zones."""
        sh, s_at = path_waypoints(q0, q1, rho)
        length = dubins.shortest_path(q0, q1, rho).length_m
        f = np.asarray(s_at) / length if length > 0 else np.zeros(len(s_at))
        piece = [np.array([x, y, z0 + (z1 - z0) * t]) for (x, y), t in zip(sh, f)]
        ends = [np.array([q0[0], q0[1], z0])] + piece + [np.array([q1[0], q1[1], z1])]
        if not _clear_of_no_fly(ends, ko):
            return None
        return length, piece

    def ends(v, step):
        """The nearest kept waypoint on the far side of vantage waypoint v (towards
        ``step``) with some heading at v reached clear of the zones: (k, {h: piece})."""
        k = v + step
        while 0 <= k < len(pts) and abs(k - v) <= _REHEAD_REACH:
            pieces = {}
            for i, h in enumerate(hs):
                q0, q1 = (pose(k), pose(v, h)) if step < 0 else (pose(v, h), pose(k))
                z0, z1 = (pts[k][2], pts[v][2]) if step < 0 else (pts[v][2], pts[k][2])
                got = clear_piece(q0, q1, z0, z1)
                if got is not None:
                    pieces[i] = got
            if pieces:
                return k, pieces
            if is_vantage[k]:
                return None
            k += step
        return None

    before, after = ends(va, -1), ends(vb, +1)
    if before is None or after is None:
        return None
    (a, into), (b, out_of) = before, after
    options = sorted((into[i][0] + dubins.shortest_path(pose(va, hs[i]), pose(vb, hs[j]),
                                                        rho).length_m + out_of[j][0], i, j)
                     for i in into for j in out_of)
    for _, i, j in options[:60]:
        middle = clear_piece(pose(va, hs[i]), pose(vb, hs[j]), pts[va][2], pts[vb][2])
        if middle is not None:
            return a, b, [*into[i][1], va, *middle[1], vb, *out_of[j][1]]
    return None


def _repair_fixed_wing(tour: Tour, home_xy_m, ko: KeepOut, vehicle: FixedWing):
    """No-fly crossings: Dubins detours (:func:`_dubins_detour`) between the safe waypoints
    either side of each run of crossing legs (through any vantage waypoint inside the run).
    Obstacles and ground: waypoint altitudes around blocked legs raised within the climb
    gradient v_ver / v, never above Z_max."""
    wps = list(tour.waypoints)
    unrepaired: list[str] = []
    detours = 0
    pts = np.array([_amsl(ko, w) for w in wps])
    # 1. runs of legs into no-fly zones, replaced by Dubins detours
    crossing = [bool(check_leg(pts[k], pts[k + 1], ko).no_fly) for k in range(len(pts) - 1)]
    # a straight pass lead (rectangle footprints: the photo is taken on the pass heading) is
    # kept as a vantage waypoint is: detours start and end outside it, passes are not re-headed
    leads = any(w.pass_lead for w in wps)
    if any(crossing):
        is_v = [w.vantage_index is not None or w.pass_lead for w in wps]
        keep = list(range(len(wps)))          # indices of the original waypoints kept
        extra: dict[int, list] = {}           # detour points inserted after waypoint i
        k = 0
        while k < len(crossing):
            if not crossing[k]:
                k += 1
                continue
            j = k
            while j < len(crossing) and crossing[j]:
                j += 1
            anchors = [k] + [i for i in range(k + 1, j) if is_v[i]] + [j]
            for i0, i1 in zip(anchors[:-1], anchors[1:]):
                found = _dubins_detour(pts, is_v, i0, i1, ko, vehicle) or \
                    _circle_detour(pts, is_v, i0, i1, ko, vehicle)
                if found is None:
                    continue   # left for the re-headed passes below
                a, b, mid = found
                detours += 1
                for i in range(a + 1, b):
                    if i in keep:
                        keep.remove(i)
                extra[a] = [_shaping_waypoint(ko, p) for p in mid]
            k = j
        out: list[TourWaypoint] = []
        for i in keep:
            out.append(wps[i])
            out.extend(extra.get(i, []))
        wps = out
        pts = np.array([_amsl(ko, w) for w in wps])
        # what is left: new pass headings at the vantage points either side, one at a time
        for _ in range(0 if leads else _MAX_REHEADED_DETOURS):
            crossing = [k for k in range(len(pts) - 1)
                        if check_leg(pts[k], pts[k + 1], ko).no_fly]
            if not crossing:
                break
            is_v = [w.vantage_index is not None for w in wps]
            found = None
            for k in crossing:
                found = _reheaded_detour(pts, is_v, k, k + 1, ko, vehicle)
                if found is not None:
                    break
            if found is None:
                break
            a, b, chain = found
            detours += 1
            wps = wps[:a + 1] + [wps[p] if isinstance(p, int) else _shaping_waypoint(ko, p)
                                 for p in chain] + wps[b:]
            pts = np.array([_amsl(ko, w) for w in wps])
        for k in range(len(pts) - 1):
            if check_leg(pts[k], pts[k + 1], ko).no_fly:
                unrepaired.append(f"leg from waypoint {k} to waypoint {k + 1}: no Dubins "
                                  f"detour around the no-fly zone found")
    ground = np.array([float(ko.ground_amsl(*p[:2])) for p in pts])
    hx, hy = home_xy_m
    grad = vehicle.v_ver_m_s / vehicle.speed_m_s
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts[:, :2], axis=0).T))])
    need = np.full(len(pts), -math.inf)
    # 2. obstacles and ground: raise the altitude profile
    for _ in range(4):   # raising one leg can make a neighbour's climb steeper: iterate
        changed = False
        for k in range(len(pts) - 1):
            block = check_leg(pts[k], pts[k + 1], ko)
            if not block.blocked or block.no_fly:
                continue
            H = block.needed_amsl_m + 0.05
            for j in (k, k + 1):
                if need[j] < H:
                    need[j] = H
                    changed = True
        if not changed:
            break
        req = np.max(need[None, :] - grad * np.abs(s[:, None] - s[None, :]), axis=1)
        raised = np.maximum(pts[:, 2], req)
        over = raised - ground > ko.limits.max_alt_m + 1e-6
        if np.any(over):
            unrepaired.append(f"waypoints {np.flatnonzero(over)[:5].tolist()}: clearing the "
                              f"obstacles needs more than max-alt {ko.limits.max_alt_m:g} m")
            raised = np.where(over, ground + ko.limits.max_alt_m, raised)
            pts[:, 2] = raised
            break
        pts[:, 2] = raised
    n_raised = 0
    new_wps = []
    for w, p, g in zip(wps, pts, ground):
        alt = float(p[2] - g)
        if alt > w.alt_m + 1e-9:
            n_raised += 1
            new_wps.append(replace(w, alt_m=alt))
        else:
            new_wps.append(w)
    for k in range(len(pts) - 1):
        block = check_leg(pts[k], pts[k + 1], ko)
        if block.blocked:
            unrepaired.append(f"leg from waypoint {k} to waypoint {k + 1}: " + _what(block))
    g_home = float(ko.ground_amsl(hx, hy))
    if tour.take_off_top_m is not None:
        # the straight climb-out to the top and the landing glide home along it
        t = tour.take_off_top_m
        top = np.array([t[0], t[1], t[2] + float(ko.ground_amsl(t[0], t[1]))])
        launch = np.array([hx, hy, g_home])
        for name, block in (("take-off climb", _climb_line_block(launch, top, ko)),
                            ("landing glide", _climb_line_block(launch, pts[-1], ko))):
            if block is not None:
                unrepaired.append(f"{name}: " + _what(block))
    else:
        first = np.array([hx, hy, pts[0][2] - ground[0] + g_home])
        for a, b, name in ((first, pts[0], "take-off leg"),
                           (pts[-1], np.array([hx, hy, pts[-1][2]]), "return leg")):
            block = check_leg(a, b, ko)
            if block.blocked:
                unrepaired.append(f"{name}: " + _what(block))
    report = RepairReport(legs_checked=len(pts) + 1, detours=detours, raised_waypoints=n_raised,
                          unrepaired=tuple(dict.fromkeys(unrepaired)))
    if n_raised == 0 and not detours and not unrepaired:
        return tour, report
    status = tour.status if not unrepaired else PlannerStatus.INFEASIBLE
    take_off = np.array([hx, hy, float(new_wps[0].alt_m) + float(ko.ground_amsl(hx, hy))])
    path = _flown_polyline(take_off, new_wps, np.array([hx, hy, pts[-1][2]]), ko)
    length = float(np.linalg.norm(np.diff(path[:, :2], axis=0), axis=1).sum())
    added = (length - tour.length_m) / vehicle.speed_m_s
    report = replace(report, added_time_s=max(added, 0.0))
    return replace(tour, waypoints=new_wps, path_m=path, length_m=length,
                   time_s=tour.time_s + max(added, 0.0), status=status,
                   path_repair=report.as_dict()), report


def _climb_line_block(low_m: np.ndarray, high_m: np.ndarray, ko: KeepOut) -> Optional[LegBlock]:
    """What blocks a straight climb from the ground at ``low_m`` to ``high_m`` (x, y, z AMSL),
    or None: obstacles and no-fly zones all along, the ground from c2 above ``low_m`` on."""
    rise = float(high_m[2] - low_m[2])
    f = min(1.0, ko.limits.clearance_m / rise) if rise > 0 else 1.0
    mid = low_m + (high_m - low_m) * f
    for a, b, terrain in ((low_m, mid, False), (mid, high_m, True)):
        block = check_leg(a, b, ko, terrain_check=terrain)
        if block.blocked:
            return block
    return None


def _what(block: LegBlock) -> str:
    return ", ".join([f"no-fly zone {k}" for k in block.no_fly]
                     + [f"obstacle {k}" for k in block.obstacles]
                     + (["terrain"] if block.terrain else []))


#: launch headings tried, either side of the preferred one (deg)
LAUNCH_HEADING_STEP_DEG = 2.5


def fixed_wing_leg_keep_out(terrain: Terrain, vehicle: FixedWing, limits: Limits):
    """The no-fly zones as the fixed-wing tour planners should keep their Dubins legs from
    them (a :class:`..tours.fixedwing.keep_out.LegKeepOut`), or None without zones.

    The repair judges the straight legs between the written waypoints, sampled every
    margin: one is clear of a zone when its samples keep w + margin from it
    (:func:`check_leg`). The keep-out judges the same legs (the waypoints the tour will write
    on each Dubins path) by their exact distance, and asks w + 2·margin: a leg it passes
    the repair leaves alone, with one margin to spare.
    Obstacles are not in it: a fixed wing clears them by climbing, which costs no length."""
    from ..tours.fixedwing.keep_out import LegKeepOut

    if not terrain.no_fly:
        return None
    # KeepOut.build's w and margin, without its obstacle tops and trees (not used here)
    clearance_m = corridor_half_width_m(vehicle, limits) + 2 * PLANNER_MARGIN_M
    return LegKeepOut.from_polygons(list(terrain.no_fly), clearance_m)


def safe_take_off_heading_rad(home_xy_m, climb_to_agl_m: float, preferred_rad: float,
                              ko: KeepOut, vehicle: FixedWing) -> float:
    """A fixed wing's launch heading whose straight-ahead climb (at v_ver / v, to
    ``climb_to_agl_m``, then one turn radius more) clears every no-fly zone and obstacle,
    and whose turn at the top of the climb back onto the landing glide (the shortest Dubins
    turn onto the reverse heading through the same point, as its waypoints are written: see
    ``tours.fixedwing.planners.with_landing``) clears every no-fly zone: the preferred heading
    if it does, else the nearest one in steps of :data:`LAUNCH_HEADING_STEP_DEG` (fine enough
    for a gap between two buildings); if none has both, the nearest whose climb is clear
    (the repair and the path certificate then judge the turn); the preferred one if none."""
    from ..tours.fixedwing.dubins import path_waypoints

    hx, hy = home_xy_m
    g0 = float(ko.ground_amsl(hx, hy))
    run = climb_to_agl_m * vehicle.speed_m_s / vehicle.v_ver_m_s
    rho = vehicle.min_turn_radius_m
    half = int(round(180.0 / LAUNCH_HEADING_STEP_DEG))

    def turn_clear(top, h) -> bool:
        if ko.no_fly_tree is None:
            return True
        q0 = (float(top[0]), float(top[1]), h)
        sh, _ = path_waypoints(q0, (q0[0], q0[1], h + math.pi), rho)
        chain = [top, *(np.array([x, y, top[2]]) for x, y in sh), top]
        return _clear_of_no_fly(chain, ko)

    climb_only = None
    for step in range(0, half + 1):
        for sign in ((1,) if step in (0, half) else (1, -1)):
            h = preferred_rad + sign * math.radians(LAUNCH_HEADING_STEP_DEG * step)
            u = np.array([math.cos(h), math.sin(h)])
            a = np.array([hx, hy, g0])
            top = np.array([hx + u[0] * run, hy + u[1] * run, g0 + climb_to_agl_m])
            on = top + np.array([*(u * rho), 0.0])
            if _climb_line_block(a, top, ko) is None and not check_leg(top, on, ko).blocked:
                if turn_clear(top, h):
                    return h
                if climb_only is None:
                    climb_only = h
    return preferred_rad if climb_only is None else climb_only


def repair_fleet(fleet_plan: FleetPlan, terrain: Terrain, vehicle: Vehicle,
                 limits: Limits, vantage_points_m: Optional[np.ndarray] = None) -> FleetPlan:
    """Every tour of the fleet with its blocked legs repaired (transits included)."""
    ko = KeepOut.build(terrain, vehicle, limits)
    tours = [repair_tour(t, terrain.home_xy_m, ko, vehicle, vantage_points_m)[0]
             for t in fleet_plan.tours]
    return replace(fleet_plan, tours=tours)


# --------------------------------------------------------------------------- tour order

#: time (s) a multirotor is taken to lose at each bend of a detour, for ranking tour orders
#: only (half a stop from cruise speed: v_hor / (2·a_hor))
def _bend_s(vehicle: Multirotor) -> float:
    return 0.5 * float(vehicle.v_hor_m_s) / float(vehicle.a_hor_m_s2)


def crossing_penalty_s(points_m: np.ndarray, home_m: np.ndarray, terrain: Terrain,
                       vehicle: Vehicle, limits: Limits) -> Optional[np.ndarray]:
    """For a multirotor tour planner's order: the time (s) that the straight leg between
    two of home and the points (row 0 home, then ``points_m`` (n, 3) x, y, alt AGL in the
    local frame) would add when the repair takes it round the no-fly zones: the extra
    length of the shortest path round them (one visibility graph over the zones' keep-out
    corners and all the points, Dijkstra from each) at v_hor, plus :func:`_bend_s` per bend.
    (Obstacles are left out: a climb over one is often cheap, and a crude estimate of it
    ranked orders worse on the urban block.) An estimate for ranking orders (the repaired
    tour is timed by the velocity model); 0 where no path is found; None without no-fly
    zones or for a fixed wing."""
    if not terrain.no_fly or not isinstance(vehicle, Multirotor):
        return None
    ko = KeepOut.build(terrain, vehicle, limits)
    return _no_fly_penalty_s(points_m, home_m, ko, vehicle)


def _no_fly_penalty_s(points_m, home_m, ko: KeepOut, vehicle: Multirotor) -> np.ndarray:
    from scipy.sparse import csr_matrix  # here, not at the top: ~0.3 s of start-up
    from scipy.sparse.csgraph import dijkstra

    nodes_xy = np.vstack([np.asarray(home_m, float)[None, :2],
                          np.asarray(points_m, float).reshape(-1, 3)[:, :2]])
    m = len(nodes_xy)
    circ = 1.0 / math.cos(math.pi / (4 * _GRAPH_QUAD_SEGS))
    polys = [z.buffer((ko.w_m + 2 * ko.margin_m) * circ, quad_segs=_GRAPH_QUAD_SEGS)
             for z in ko.no_fly]
    blocked = unary_union(polys)
    inner = blocked.buffer(-1e-3)
    shapely.prepare(inner)
    corners = [np.asarray(r.coords)[:-1, :2] for g in getattr(blocked, "geoms", [blocked])
               for r in [g.exterior, *g.interiors]]
    P = np.vstack([nodes_xy, *corners])
    N = len(P)
    ii, jj = np.triu_indices(N, 1)
    lines = shapely.linestrings(np.stack([P[ii], P[jj]], axis=1))
    free = ~shapely.intersects(inner, lines)   # the prepared geometry first: ~6x quicker
    straight = np.hypot(*(P[ii] - P[jj]).T)
    fi, fj, fw = ii[free], jj[free], straight[free]
    graph = csr_matrix((np.concatenate([fw, fw]), (np.concatenate([fi, fj]),
                                                   np.concatenate([fj, fi]))), shape=(N, N))
    dist, pred = dijkstra(graph, indices=np.arange(m), return_predecessors=True)
    direct = np.hypot(*(nodes_xy[:, None, :] - nodes_xy[None, :, :]).transpose(2, 0, 1))
    pen = np.zeros((m, m))
    bend = _bend_s(vehicle)
    for i in range(m):
        for j in range(i + 1, m):
            if not math.isfinite(dist[i, j]) or dist[i, j] <= direct[i, j] + 1e-6:
                continue
            bends, k = 0, int(pred[i, j])
            while k != i and k >= 0:
                bends += 1
                k = int(pred[i, k])
            pen[i, j] = pen[j, i] = (dist[i, j] - direct[i, j]) / vehicle.v_hor_m_s \
                + bend * bends
    return pen
