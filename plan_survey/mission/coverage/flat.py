"""Flat-ground coverage certificate, and certificate-driven repair and pruning.

Frame: the terrain's local metric frame (x east, y north, metres). Radii are the flat-ground
footprint radii R = alt·tan(α/2) (eq. 5.3).

**Certificate** (:func:`certify_flat`): exact planar geometry, independent of the generator.
The region (union of the areas, holes excluded) minus the union of the footprint disks is
computed with GEOS; its area is the uncovered area. A shapely buffer of a point is a regular
polygon *inscribed* in the circle, so it under-approximates the true footprint: a region that
this polygon union covers is certainly covered by the true disks. The certificate is therefore
conservative (it can only under-report coverage), never optimistic. With ``CERT_QUAD_SEGS``
= 32 segments per quarter circle the polygon's inradius is R·cos(π/128) ≈ 0.99970·R, so the
loss is 0.03 % of the radius; the generator plans with :func:`planning_radius_m`, slightly
below that inradius, so a correct generator output certifies at exactly 1.0.

**Repair** (:func:`repair_and_prune`): greedy set cover of the uncovered pieces over candidate
positions (points inside the pieces, their representative points, a candidate grid), then
removal of points whose removal keeps the certificate. ``certify`` is pluggable: the
line-of-sight certificate for obstacles/DEMs has the same signature
``certify(vantage, terrain, camera) -> CoverageCertificate``.
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Callable

import numpy as np
import shapely
from shapely.ops import unary_union

from ...models import Camera, Limits
from ...terrain.checks import allowed_positions
from ...terrain.model import Terrain
from ..types import CoverageCertificate, PlannerStatus, VantageSet

#: segments per quarter circle of the certificate's footprint polygons
CERT_QUAD_SEGS = 32
#: relative safety margin below the polygon inradius, larger than GEOS' rounding at any
#: realistic coordinate magnitude once coordinates are local (≤ 1e6 m ⇒ ~1e-10 m rounding)
_PLAN_MARGIN_REL = 1e-6

Certifier = Callable[[VantageSet, Terrain, Camera], CoverageCertificate]


def planning_radius_m(footprint_radius_m: float, quad_segs: int = CERT_QUAD_SEGS) -> float:
    """Radius (m) a generator should plan with so that :func:`certify_flat` certifies it.

    The inradius R·cos(π/(4·quad_segs)) of the inscribed footprint polygon, less a relative
    margin of 1e-6 against floating-point rounding.
    """
    return footprint_radius_m * math.cos(math.pi / (4 * quad_segs)) * (1.0 - _PLAN_MARGIN_REL)


def footprints(vantage: VantageSet, quad_segs: int = CERT_QUAD_SEGS) -> np.ndarray:
    """Footprint polygons (inscribed in the true disks) of a vantage set, as a shapely array."""
    return shapely.buffer(
        shapely.points(vantage.xy_m), vantage.footprint_radius_m, quad_segs=quad_segs
    )


def certify_flat(vantage: VantageSet, terrain: Terrain, camera: Camera) -> CoverageCertificate:
    """Exact flat-ground certificate: region minus the union of footprint disks.

    Uses ``vantage.footprint_radius_m`` (R = alt·tan(α/2); ``camera`` is accepted for the
    common certifier signature). Coordinates are shifted to the region's lower-left corner
    first so GEOS works with small numbers (UTM northings are ~6e6 m).
    """
    region = terrain.region
    area = float(region.area)
    if len(vantage) == 0:
        return CoverageCertificate(
            fraction_seen=0.0 if area > 0 else 1.0, uncovered_area_m2=area, area_m2=area,
            method="exact-disk-union", uncovered=region,
        )
    x0, y0 = region.bounds[0], region.bounds[1]
    local_region = shapely.transform(region, lambda c: c - (x0, y0))
    shifted = replace(vantage, xy_m=vantage.xy_m - (x0, y0))
    disks = unary_union(footprints(shifted))
    rest = local_region.difference(disks)
    unc_area = float(rest.area)
    uncovered = shapely.transform(rest, lambda c: c + (x0, y0)) if not rest.is_empty else rest
    fraction = 1.0 if unc_area <= 0.0 else max(0.0, 1.0 - unc_area / area)
    return CoverageCertificate(
        fraction_seen=fraction, uncovered_area_m2=unc_area, area_m2=area,
        method="exact-disk-union", uncovered=uncovered,
    )




def _candidates(uncovered, allowed, radius_m: float, sep_m: float, existing: np.ndarray,
                rng: np.random.Generator) -> np.ndarray:
    """Candidate positions for repair: inside each uncovered piece (representative point and
    a few random interior points), and a grid of spacing ~R/3 over the uncovered parts'
    surroundings, all inside ``allowed`` and at least ``sep_m`` from existing points."""
    from scipy.spatial import cKDTree  # here, not at the top: ~0.3 s of start-up
    pieces = [g for g in shapely.get_parts(uncovered) if g.area > 0]
    cand = []
    for g in pieces:
        cand.append(np.array(g.representative_point().coords[0]))
        gx0, gy0, gx1, gy1 = g.bounds
        pts = rng.uniform((gx0, gy0), (gx1, gy1), size=(16, 2))
        cand.extend(pts[shapely.contains_xy(g, pts[:, 0], pts[:, 1])])
    zone = shapely.intersection(shapely.buffer(uncovered, radius_m * 0.999, quad_segs=8), allowed)
    if not zone.is_empty:
        zx0, zy0, zx1, zy1 = zone.bounds
        step = max(radius_m / 3.0, sep_m)
        gx, gy = np.meshgrid(np.arange(zx0, zx1 + step, step), np.arange(zy0, zy1 + step, step))
        grid = np.column_stack([gx.ravel(), gy.ravel()])
        cand.extend(grid[shapely.contains_xy(zone, grid[:, 0], grid[:, 1])])
    if not cand:
        return np.empty((0, 2))
    cand = np.array(cand, float).reshape(-1, 2)
    # a candidate inside an uncovered piece but outside ``allowed`` (e.g. in a no-fly zone)
    # is moved to the nearest allowed point
    # robustly inside: ~1 mm from the boundary, so no rounding puts a waypoint outside
    inner = allowed.buffer(-min(1e-3, radius_m * 1e-4))
    inner = inner if not inner.is_empty else allowed
    inside = shapely.covers(inner, shapely.points(cand))
    if not inside.all():
        lines = shapely.shortest_line(inner, shapely.points(cand[~inside]))
        cand[~inside] = shapely.get_coordinates(lines)[0::2]
    if len(existing):
        d, _ = cKDTree(existing).query(cand)
        cand = cand[d >= sep_m]
    return cand


def _greedy_cover(cand: np.ndarray, uncovered, radius_m: float, sep_m: float) -> list[int]:
    """Lazy greedy set cover of ``uncovered`` by footprint polygons around ``cand``.

    Gains (area newly covered) only shrink as points are picked (submodularity), so a
    candidate is re-evaluated only when it reaches the top of the heap. The uncovered set is
    kept cut into square tiles of side 2R so each evaluation only touches the few tiles under
    one footprint. Picks stay at least ``sep_m`` apart. Returns the picked indices in order.
    """
    import heapq

    disks = shapely.buffer(shapely.points(cand), radius_m, quad_segs=CERT_QUAD_SEGS)
    side = 2.0 * radius_m
    x0, y0, x1, y1 = uncovered.bounds
    nx = max(1, int(math.ceil((x1 - x0) / side)))
    ny = max(1, int(math.ceil((y1 - y0) / side)))
    tiles = np.array([shapely.clip_by_rect(uncovered, x0 + a * side, y0 + b * side,
                                           x0 + (a + 1) * side, y0 + (b + 1) * side)
                      for b in range(ny) for a in range(nx)], dtype=object)

    def under(i):
        cx, cy = cand[i]
        a0 = max(0, int((cx - radius_m - x0) // side))
        a1 = min(nx - 1, int((cx + radius_m - x0) // side))
        b0 = max(0, int((cy - radius_m - y0) // side))
        b1 = min(ny - 1, int((cy + radius_m - y0) // side))
        return [b * nx + a for b in range(b0, b1 + 1) for a in range(a0, a1 + 1)]

    def gain(i):
        t = under(i)
        return float(shapely.area(shapely.intersection(disks[i], tiles[t])).sum()) if t else 0.0

    heap = [(-gain(i), i) for i in range(len(cand))]
    heap = [h for h in heap if h[0] < 0]
    heapq.heapify(heap)
    picks: list[int] = []
    tiny = 1e-9 * max(radius_m, 1.0) ** 2
    while heap:
        _, i = heapq.heappop(heap)
        if picks and np.min(np.hypot(*(cand[picks] - cand[i]).T)) < sep_m:
            continue
        g = gain(i)
        if g <= tiny:
            continue
        if heap and g < -heap[0][0]:
            heapq.heappush(heap, (-g, i))
            continue
        picks.append(i)
        t = under(i)
        tiles[t] = shapely.difference(tiles[t], disks[i])
    return picks


def repair_and_prune(vantage: VantageSet, terrain: Terrain, camera: Camera, limits: Limits,
                     certify: Certifier = certify_flat, *, seed: int = 0,
                     max_rounds: int = 200, max_prune_all: int = 150) -> VantageSet:
    """Add points until ``certify`` passes, then drop points it does not need.

    Repair is greedy set cover: each round, over the candidate positions
    (:func:`_candidates`) around what the certificate reports uncovered, pick points by lazy
    greedy (largest newly covered area first) until the pieces are covered, then re-certify. New points take the vantage set's altitude (the lowest one if it varies) and
    respect the waypoint constraints: over the area, outside no-fly zones, at least
    ``limits.separation_m`` from the others. Pruning then tries removing each point (smallest
    own contribution first) and keeps the removal if the certificate still passes.
    Returns status INFEASIBLE (and the best attempt) if it cannot certify.
    """
    from scipy.spatial import cKDTree  # here, not at the top: ~0.3 s of start-up
    rng = np.random.default_rng(seed)
    alt = float(np.min(vantage.alt_m)) if len(vantage) else float(
        limits.altitude_m if limits.altitude_m is not None else limits.max_alt_m)
    radius = camera.footprint_radius_m(alt)
    allowed = allowed_positions(terrain, limits)
    xy = np.asarray(vantage.xy_m, float).reshape(-1, 2)
    alts = np.asarray(vantage.alt_m, float)
    radii = np.asarray(vantage.footprint_radius_m, float)
    added = 0

    def make(xy_, alts_, radii_, **kw):
        return replace(vantage, xy_m=xy_.reshape(-1, 2), alt_m=alts_, footprint_radius_m=radii_,
                       **kw)

    cert = certify(vantage, terrain, camera)
    rounds = 0
    while not cert.certified and rounds < max_rounds:
        rounds += 1
        before = cert.uncovered_area_m2
        unc = cert.uncovered
        if unc is None or unc.is_empty:  # a certifier without geometry: search the whole area
            unc = terrain.region
        cand = _candidates(unc, allowed, radius, limits.separation_m, xy, rng)
        if len(cand) == 0:
            break
        picks = _greedy_cover(cand, unc, radius, limits.separation_m)
        if not picks:
            break
        xy = np.vstack([xy, cand[picks]])
        alts = np.append(alts, np.full(len(picks), alt))
        radii = np.append(radii, np.full(len(picks), radius))
        added += len(picks)
        cert = certify(make(xy, alts, radii), terrain, camera)
        if cert.uncovered_area_m2 >= before * (1.0 - 1e-9) and not cert.certified:
            break  # a round that sees nothing new: the rest is out of reach
    if not cert.certified:
        return make(xy, alts, radii, status=PlannerStatus.INFEASIBLE,
                    notes={**vantage.notes, "repair_added": added, "repair_rounds": rounds,
                           "repair_uncovered_m2": cert.uncovered_area_m2})
    # prune: try the points with the smallest own contribution first. Each try is a full
    # certification, so on large sets only the points whose redundancy the repair can have
    # changed (the added ones and those within 2R of them) are tried.
    removed = 0
    if len(xy) > 1:
        polys = shapely.buffer(shapely.points(xy), radii, quad_segs=8)
        order = np.argsort(shapely.area(shapely.intersection(polys, terrain.region)))
        if len(xy) > max_prune_all:
            new = xy[len(xy) - added:] if added else np.empty((0, 2))
            near = (cKDTree(new).query(xy)[0] <= 2.0 * radii) if added else np.zeros(len(xy), bool)
            order = order[near[order]]
        keep = np.ones(len(xy), bool)
        for i in order:
            keep[i] = False
            if keep.any() and certify(make(xy[keep], alts[keep], radii[keep]), terrain,
                                      camera).certified:
                removed += 1
            else:
                keep[i] = True
        xy, alts, radii = xy[keep], alts[keep], radii[keep]
    status = vantage.status if vantage.status != PlannerStatus.INFEASIBLE else PlannerStatus.EXACT
    return make(xy, alts, radii, status=status,
                notes={**vantage.notes, "repair_added": added, "repair_rounds": rounds,
                       "prune_removed": removed})
