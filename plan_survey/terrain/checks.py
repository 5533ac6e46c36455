"""Terrain checks for occlusion-aware planning, and the safety envelope of a vantage point.

Rules (docs/terrain.md):

* an obstacle's top face must lie inside its footprint;
* **see-over rule**: a vantage point must stay ``clearance_m`` (c2) above every roof it
  hovers over and never above ``max_alt_m`` (Z_max) above the terrain beneath, so an
  obstacle with ``height_m + clearance_m ≥ max_alt_m`` cannot be over-flown by any vantage
  point: nothing could see the ground behind it from above it. That is bad input
  (exit 2), not a silent plan around it.

Safety of a vantage point p = (x, y, alt AGL) (eq. 5.4): altitude within
[min_alt_m, max_alt_m] above the terrain beneath; distance to every obstacle solid and to
the terrain surface ≥ c2 (so never inside an obstacle); not over a no-fly zone. Frusta are
treated as their bounding prism (footprint × top) here — conservative.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np
import shapely

from ..errors import InputError
from ..models import Limits
from .model import Terrain
from .visibility import Occluders

#: extra distance (m) the planners keep beyond what the path certificate requires
PATH_MARGIN_M = 0.5


def check_obstacles(terrain: Terrain, limits: Limits) -> None:
    """Raise InputError (one line, naming the feature) for obstacles no plan can handle."""
    for k, ob in enumerate(terrain.obstacles):
        idx = ob.feature_index if ob.feature_index is not None else k
        if not ob.height_m >= 0 or not math.isfinite(ob.height_m):
            raise InputError(terrain.source, f"obstacle height_m must be a number >= 0, "
                             f"got {ob.height_m}", idx)
        # 1 mm: what a lon/lat round trip of the GeoJSON can move a vertex, with room
        tol = 1e-3
        if not ob.footprint.buffer(tol).contains(ob.top):
            raise InputError(terrain.source, "obstacle top face is not inside its footprint",
                             idx)
        if ob.height_m + limits.clearance_m >= limits.max_alt_m:
            raise InputError(
                terrain.source,
                f"obstacle {ob.height_m:g} m tall: with clearance {limits.clearance_m:g} m it "
                f"reaches the ceiling max-alt {limits.max_alt_m:g} m, so no vantage point "
                f"can see over it (needs height + clearance < max-alt)", idx)


def min_safe_alt_agl_m(x_m: float, y_m: float, terrain: Terrain, occ: Occluders,
                       limits: Limits) -> float:
    """Lowest AGL altitude at (x, y) meeting min-alt and the c2 clearance to the terrain
    surface and to every obstacle (bounding prisms): within c2 + δ of a footprint, c2 above
    its top, so that the δ-neighbourhood flown through is clear as the path certificate
    requires."""
    c2 = limits.clearance_m
    g = float(occ.ground(np.array([x_m]), np.array([y_m]))[0])
    need = g + limits.min_alt_m
    if occ.dem is not None:
        # the ground near the point, flown through within δ, is below it by c2; the reach
        # is the one the path planner judges a leg's ground by (path_repair.terrain_reach_m)
        w = limits.delta_m
        piece = max(PATH_MARGIN_M, min(occ.dem.res_m / 2.0, w))
        reach_dem = max(c2, w + piece + PATH_MARGIN_M)
        need = max(need, occ.dem.max_within_m(x_m, y_m, reach_dem) + c2)
    # the aircraft passes anywhere within δ of the point: the flown-path rule (path
    # certificate) wants c2 + δ horizontally from a footprint, or c2 above its top
    reach = c2 + limits.delta_m + PATH_MARGIN_M
    for ob, top in zip(terrain.obstacles, occ.obstacle_tops_amsl_m):
        d = float(shapely.distance(ob.footprint, shapely.Point(x_m, y_m)))
        if d < reach:
            need = max(need, top + c2)
    return need - g


def allowed_positions(terrain: Terrain, limits: Optional[Limits] = None):
    """Where vantage points may be (2-D): over the areas (roofs included), and with
    ``limits`` at least δ + :data:`PATH_MARGIN_M` from every no-fly zone (the aircraft passes
    within δ of the point, and no part of its corridor may enter the zone; a detour that
    starts there steps out of its own berth first, see path_repair)."""
    allowed = terrain.region
    if terrain.no_fly:
        keep_off = 0.0 if limits is None else limits.delta_m + PATH_MARGIN_M
        zones = terrain.no_fly_union
        allowed = allowed.difference(zones.buffer(keep_off) if keep_off > 0 else zones)
    return allowed


def vantage_violations(xy_m: np.ndarray, alt_agl_m: np.ndarray, terrain: Terrain,
                       occ: Occluders, limits: Limits, *, tol_m: float = 1e-6) -> list[str]:
    """Human-readable safety violations of a vantage set (empty list: all safe).

    Checks every point's altitude band, c2 clearance (terrain and obstacles), position
    (over the area, not over no-fly) and the pairwise 3-D separation ≥ c1.
    """
    out: list[str] = []
    xy = np.asarray(xy_m, float).reshape(-1, 2)
    alt = np.asarray(alt_agl_m, float).reshape(-1)
    allowed = allowed_positions(terrain, limits).buffer(max(tol_m, 1e-9))
    for k, ((x, y), a) in enumerate(zip(xy, alt)):
        if a < limits.min_alt_m - tol_m:
            out.append(f"point {k}: {a:.3f} m AGL below min-alt {limits.min_alt_m} m")
        if a > limits.max_alt_m + tol_m:
            out.append(f"point {k}: {a:.3f} m AGL above max-alt {limits.max_alt_m} m")
        need = min_safe_alt_agl_m(x, y, terrain, occ, limits)
        if a < need - tol_m:
            out.append(f"point {k}: {a:.3f} m AGL closer than clearance "
                       f"{limits.clearance_m} m to an obstacle or the terrain")
        if not allowed.contains(shapely.Point(x, y)):
            out.append(f"point {k}: outside the area or over a no-fly zone")
    if len(xy) > 1:
        z = occ.ground(xy[:, 0], xy[:, 1]) + alt
        p = np.column_stack([xy, z])
        from scipy.spatial import cKDTree

        pairs = cKDTree(p).query_pairs(limits.separation_m - tol_m)
        for i, j in sorted(pairs):
            out.append(f"points {i} and {j}: {np.linalg.norm(p[i] - p[j]):.3f} m apart, "
                       f"below separation {limits.separation_m} m")
    return out


def ceiling_ok(alt_agl_m: float, limits: Limits, tol_m: float = 1e-9) -> bool:
    return alt_agl_m <= limits.max_alt_m + tol_m


def clamp_alt(alt_agl_m: float, lo: float, limits: Limits) -> Optional[float]:
    """max(alt, lo) if that is under the ceiling, else None (no safe altitude here)."""
    a = max(alt_agl_m, lo)
    return a if ceiling_ok(a, limits) else None


#: most vantage points a plan may need, estimated before planning (the lattice at the
#: highest allowed altitude), with obstacles or a DEM (line of sight)
MAX_VANTAGE_ESTIMATE = 5_000
#: the same for a tiled plan (each tile holds a few hundred; the seams and the whole-area
#: certificate grow about linearly): a 30 km × 30 km square at 120 m needs ~72,000
MAX_TILED_VANTAGE_ESTIMATE = 200_000
#: the same on flat open ground (no obstacles, no DEM) for a multirotor with the SOM planner:
#: every stage's time and memory scale near-linearly there (issue 16); peak RSS is about
#: 250 MB + 0.16 MB per vantage point (1.6 GB at 8,976), so ~2 GB at this estimate (real
#: counts run ~1.1x the estimate)
MAX_VANTAGE_ESTIMATE_OPEN = 10_000


#: the tour planners whose memory is linear in the count (the others build n × n matrices)
LINEAR_MEMORY_PLANNERS = ("auto", "som")


def vantage_estimate_limit(terrain: Terrain, vehicle_kind: Optional[str] = None,
                           planner: str = "auto") -> int:
    """MAX_VANTAGE_ESTIMATE_OPEN on flat open ground for a multirotor with the default
    (SOM) planner, MAX_VANTAGE_ESTIMATE otherwise (and when the vehicle is not given)."""
    open_ground = not terrain.obstacles and terrain.is_flat
    lean = vehicle_kind == "multirotor" and planner in LINEAR_MEMORY_PLANNERS
    return MAX_VANTAGE_ESTIMATE_OPEN if open_ground and lean else MAX_VANTAGE_ESTIMATE


def estimated_vantage_count(terrain: Terrain, camera, limits: Limits) -> int:
    """A lower estimate of the vantage points: the area over the hexagon a footprint of
    radius R (at ``altitude_m`` or ``max_alt_m``) covers in a lattice, (3√3/2)·R², and at
    least one per area."""
    alt = limits.altitude_m if limits.altitude_m is not None else limits.max_alt_m
    r = camera.footprint_radius_m(alt)
    cell_m2 = 1.5 * math.sqrt(3.0) * r * r
    return max(len(terrain.areas), int(math.ceil(terrain.area_m2 / cell_m2)))


def check_problem_size(terrain: Terrain, camera, limits: Limits, uavs: int, *,
                       tiled: bool = False, vehicle_kind: Optional[str] = None,
                       planner: str = "auto") -> None:
    """Refuse, before any planning, a problem beyond the stated limits (docs/terrain-input.md,
    "Limits"): more than MAX_UAVS UAVs, or an area needing more than MAX_VANTAGE_ESTIMATE
    vantage points (MAX_VANTAGE_ESTIMATE_OPEN on flat open ground for a multirotor with the
    SOM planner, see :func:`vantage_estimate_limit`; this holds with --force too: it bounds
    memory and time)."""
    from ..models import MAX_UAVS

    if uavs > MAX_UAVS:
        raise InputError("uavs", f"at most {MAX_UAVS} UAVs per plan, got {uavs} "
                                   "(split the area into several plans)")
    from .simplify import check_vertex_limit

    check_vertex_limit(terrain, camera, limits)
    n = estimated_vantage_count(terrain, camera, limits)
    limit = (MAX_TILED_VANTAGE_ESTIMATE if tiled
             else vantage_estimate_limit(terrain, vehicle_kind, planner))
    if n > limit:
        alt = limits.altitude_m if limits.altitude_m is not None else limits.max_alt_m
        raise InputError(terrain.source, f"the area ({terrain.area_m2 / 1e6:,.1f} km²) needs "
                         f"about {n:,} vantage points at {alt:g} m, above the limit of "
                         f"{limit:,}; raise --max-alt or --fov, "
                         + ("or split the area" if tiled else "or plan it in tiles "
                            "(--tiles auto)"))

