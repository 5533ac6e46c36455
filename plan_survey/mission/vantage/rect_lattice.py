"""Rectangular lattice of vantage points for a rectangular camera on flat, open ground.

The footprint of a nadir camera is a W·h/F × H·h/F rectangle (sensor W × H, focal F, height
h), its top edge facing the vehicle's yaw ψ. Rectangles of one size and yaw tile the plane on
a rectangular lattice with those spacings, so the lattice points whose rectangle meets the
area see all of it. The generator, as the hexagonal one (:mod:`.lattice`):

1. **Lattice search**: for each candidate yaw (the one given, else 0°, 90° and the directions
   of the area's longest edges, either rectangle axis along the edge) random offsets plus
   offsets aligned with the area's extent in the rotated frame; fewest rectangles meeting the
   area wins (ties: the first).
2. **Constraint 5.2**: a point off the allowed positions (off the area, near a no-fly zone) is
   moved, if it can be, to the nearest allowed point from which its rectangle still contains
   its share of the area (the centres that do form a rectangle: the share's extent in the
   rotated frame, shrunk from the footprint's); else to the nearest allowed point.
3. **Repair**: while part of the area is unseen, a rectangle is added at a representative
   point of each unseen piece (moved inside the allowed positions).
4. **Prune**: every rectangle whose share of the area is seen by the others is dropped,
   smallest share first.

Planning uses rectangles smaller by a relative 1e-6 so that the full-size certificate
(:func:`..coverage.rect.certify_rectangles`) holds with the rounding of GEOS, on a lattice
3e-6 tighter still, so that neighbours overlap rather than abut. One yaw for the
whole set (written into each vantage waypoint's NAV_WAYPOINT param4). With overlaps
(``--overlap``) every size here is the footprint shrunk by them
(:meth:`Camera.stitch_footprint_size_m`), as in the certificate.
"""
from __future__ import annotations

import math
import time

import numpy as np
import shapely
from shapely.ops import nearest_points, unary_union

from ...models import Camera, Limits
from ...terrain.checks import allowed_positions
from ...terrain.model import Terrain
from ..coverage.rect import rectangles
from ..types import PlannerStatus, VantageSet

PLAN_SHRINK = 1e-6
METHOD = "rect-lattice"


def lattice_points(region, spacing_across_m: float, spacing_along_m: float, yaw_deg: float,
                   u0: float, v0: float) -> np.ndarray:
    """Points of the rectangular lattice (axes: across and along the yaw) with offset
    (u0, v0) in the rotated frame, covering the region's bounding box with one row spare."""
    psi = math.radians(yaw_deg)
    right = np.array([math.cos(psi), -math.sin(psi)])
    fwd = np.array([math.sin(psi), math.cos(psi)])
    c = np.asarray(shapely.get_coordinates(region))
    u, v = c @ right, c @ fwd
    i0 = math.floor((u.min() - u0) / spacing_across_m) - 1
    i1 = math.ceil((u.max() - u0) / spacing_across_m) + 1
    j0 = math.floor((v.min() - v0) / spacing_along_m) - 1
    j1 = math.ceil((v.max() - v0) / spacing_along_m) + 1
    ii, jj = np.meshgrid(np.arange(i0, i1 + 1), np.arange(j0, j1 + 1))
    uu = u0 + ii.ravel() * spacing_across_m
    vv = v0 + jj.ravel() * spacing_along_m
    return np.outer(uu, right) + np.outer(vv, fwd)


def _meeting(region, pts, alt, yaw, camera) -> np.ndarray:
    rects = rectangles(pts, np.full(len(pts), alt), np.full(len(pts), yaw), camera, PLAN_SHRINK)
    hit = shapely.intersects(rects, region)
    keep = np.flatnonzero(hit)
    if len(keep):   # touching along an edge only: no share of the area
        share = shapely.area(shapely.intersection(rects[keep], region))
        keep = keep[share > 0.0]
    return pts[keep]


def candidate_yaws_deg(region, count: int = 3) -> list[float]:
    """0°, 90° and, for the ``count`` longest edges, each rectangle axis along the edge."""
    edges = []
    for poly in shapely.get_parts(region):
        for ring in [poly.exterior, *poly.interiors]:
            c = np.asarray(ring.coords)
            d = np.diff(c, axis=0)
            edges.extend(zip(np.hypot(d[:, 0], d[:, 1]), np.degrees(np.arctan2(d[:, 0],
                                                                                d[:, 1]))))
    edges.sort(key=lambda e: -e[0])
    out = [0.0, 90.0]
    for _, bearing in edges[:count]:
        for yaw in (bearing % 180.0, (bearing + 90.0) % 180.0):
            if all(min(abs(yaw - y) % 180.0, 180.0 - abs(yaw - y) % 180.0) > 1e-3 for y in out):
                out.append(float(yaw))
    return out


def search_lattice(region, camera: Camera, alt_m: float, yaws_deg, *, restarts: int = 24,
                   seed: int = 0) -> tuple[np.ndarray, float, list]:
    """(points, yaw, [(yaw, count), ...]): the fewest lattice rectangles meeting the area."""
    rng = np.random.default_rng(seed)
    w, h = camera.stitch_footprint_size_m(alt_m)
    # spacing a little below the planning rectangles: neighbours overlap (by 2e-6 of a side)
    # instead of abutting, where GEOS would leave rounding slivers between them
    su, sv = w * (1.0 - 3 * PLAN_SHRINK), h * (1.0 - 3 * PLAN_SHRINK)
    best, best_yaw, tried = None, None, []
    for yaw in yaws_deg:
        psi = math.radians(yaw)
        c = np.asarray(shapely.get_coordinates(region))
        u = c @ np.array([math.cos(psi), -math.sin(psi)])
        v = c @ np.array([math.sin(psi), math.cos(psi)])
        offsets = [(u.min() + su / 2, v.min() + sv / 2)]          # aligned with the extent
        span_u, span_v = u.max() - u.min(), v.max() - v.min()
        # centred: the spare of the last row or column split evenly on both sides
        offsets.append((u.min() + su / 2 - (math.ceil(span_u / su) * su - span_u) / 2,
                        v.min() + sv / 2 - (math.ceil(span_v / sv) * sv - span_v) / 2))
        offsets += [tuple(rng.uniform(0.0, 1.0, 2) * (su, sv)) for _ in range(restarts)]
        for u0, v0 in offsets:
            pts = _meeting(region, lattice_points(region, su, sv, yaw, u0, v0), alt_m, yaw,
                           camera)
            tried.append((float(yaw), len(pts)))
            if best is None or len(pts) < len(best):
                best, best_yaw = pts, float(yaw)
    return best, best_yaw, tried


def _uncovered(region, pts, alt, yaw, camera):
    if not len(pts):
        return region
    rects = rectangles(pts, np.full(len(pts), alt), np.full(len(pts), yaw), camera, PLAN_SHRINK)
    return region.difference(unary_union(rects))


def _inside(p: np.ndarray, allowed) -> np.ndarray:
    pt = shapely.Point(*p)
    if allowed.covers(pt):
        return p
    q = nearest_points(allowed, pt)[0]
    # a hair inside the allowed set, towards its representative point
    inner = allowed.representative_point()
    d = np.array([inner.x - q.x, inner.y - q.y])
    n = float(np.hypot(*d))
    nudged = np.array([q.x, q.y]) + (d / n * min(1e-3, n) if n > 0 else 0.0)
    return nudged if allowed.covers(shapely.Point(*nudged)) else np.array([q.x, q.y])


def _move_keeping_share(p: np.ndarray, share, allowed, camera, alt, yaw) -> np.ndarray | None:
    """The allowed centre nearest ``p`` whose (planning) rectangle contains ``share``, or
    None if there is none."""
    if share.is_empty:
        return None
    psi = math.radians(yaw)
    right = np.array([math.cos(psi), -math.sin(psi)])
    fwd = np.array([math.sin(psi), math.cos(psi)])
    c = np.asarray(shapely.get_coordinates(share))
    u, v = c @ right, c @ fwd
    w, h = camera.stitch_footprint_size_m(alt)
    a, b = w / 2 * (1 - PLAN_SHRINK), h / 2 * (1 - PLAN_SHRINK)
    u0, u1, v0, v1 = u.max() - a, u.min() + a, v.max() - b, v.min() + b
    if u0 > u1 or v0 > v1:
        return None
    corners = [(u0, v0), (u1, v0), (u1, v1), (u0, v1)]
    feasible = shapely.Polygon([uu * right + vv * fwd for uu, vv in corners])
    if u1 - u0 < 1e-9 or v1 - v0 < 1e-9:
        feasible = feasible.buffer(0.0) if feasible.area > 0 else shapely.LineString(
            [corners[0][0] * right + corners[0][1] * fwd, corners[2][0] * right
             + corners[2][1] * fwd])
    ok = feasible.intersection(allowed)
    if ok.is_empty:
        return None
    q = nearest_points(ok, shapely.Point(*p))[0]
    return np.array([q.x, q.y])


def _prune(region, pts, alt, yaw, camera) -> np.ndarray:
    rects = rectangles(pts, np.full(len(pts), alt), np.full(len(pts), yaw), camera, PLAN_SHRINK)
    shares = shapely.intersection(rects, region)
    order = np.argsort(shapely.area(shares), kind="stable")
    alive = np.ones(len(pts), bool)
    tree = shapely.STRtree(rects)
    for k in order:
        near = [j for j in tree.query(rects[k]) if j != k and alive[j]]
        if not near:
            continue
        if shares[k].difference(unary_union(rects[near])).area <= 0.0:
            alive[k] = False
    return pts[alive]


def rect_lattice_vantage_set(terrain: Terrain, camera: Camera, limits: Limits, *,
                             yaw_deg: float | None = None, seed: int = 0,
                             max_repairs: int = 200) -> VantageSet:
    """Rectangle-footprint vantage set at ``limits.altitude_m`` (else ``max_alt_m``) on flat
    open ground, see the module docstring. ``yaw_deg`` fixes the yaw; else it is searched."""
    if not camera.is_rectangular:
        raise ValueError("rectangle footprints need a rectangular camera")
    t0 = time.perf_counter()
    region_w = terrain.region
    allowed_w = allowed_positions(terrain, limits)
    alt = float(limits.altitude_m if limits.altitude_m is not None else limits.max_alt_m)
    if region_w.is_empty or allowed_w.is_empty:
        return VantageSet(np.empty((0, 2)), np.empty(0), np.empty(0), METHOD,
                          PlannerStatus.INFEASIBLE, {"reason": "no allowed waypoint position"},
                          yaw_deg=np.empty(0))
    origin = np.array(region_w.bounds[:2])
    region = shapely.transform(region_w, lambda c: c - origin)
    allowed = shapely.transform(allowed_w, lambda c: c - origin)
    yaws = [float(yaw_deg)] if yaw_deg is not None else candidate_yaws_deg(region)
    pts, yaw, tried = search_lattice(region, camera, alt, yaws, seed=seed)
    lattice_count = len(pts)
    moved = kept_share = 0
    for k in range(len(pts)):
        if allowed.covers(shapely.Point(*pts[k])):
            continue
        share = region.intersection(rectangles(pts[k:k + 1], [alt], [yaw], camera,
                                               PLAN_SHRINK)[0])
        q = _move_keeping_share(pts[k], share, allowed, camera, alt, yaw)
        kept_share += int(q is not None)
        pts[k] = q if q is not None else _inside(pts[k], allowed)
        moved += 1
    added = 0
    rest = _uncovered(region, pts, alt, yaw, camera)
    while rest.area > 0.0 and added < max_repairs:
        new = [_inside(np.array(p.representative_point().coords[0]), allowed)
               for p in shapely.get_parts(rest) if p.area > 0.0]
        if not new:
            break
        pts = np.vstack([pts, new])
        added += len(new)
        rest = _uncovered(region, pts, alt, yaw, camera)
    pts = _prune(region, pts, alt, yaw, camera)
    covered = _uncovered(region, pts, alt, yaw, camera).area <= 0.0
    sep_ok = True
    if len(pts) > 1:
        from scipy.spatial import cKDTree
        sep_ok = not len(cKDTree(pts).query_pairs(limits.separation_m))
    status = (PlannerStatus.EXACT if covered and sep_ok else
              PlannerStatus.APPROXIMATE if covered else PlannerStatus.INFEASIBLE)
    n = len(pts)
    w, h = camera.stitch_footprint_size_m(alt)
    notes = dict(generator="rectangular lattice + move inside + repair + prune",
                 yaw_deg=yaw, yaws_tried=sorted({y for y, _ in tried}),
                 lattice_count=lattice_count, moved_inside=moved,
                 moved_keeping_share=kept_share, repair_added=added,
                 count=n, altitude_m=alt, footprint_m=list(camera.footprint_size_m(alt)),
                 planned_footprint_m=[w, h], separation_ok=bool(sep_ok),
                 seed=seed, time_s=time.perf_counter() - t0)
    return VantageSet(xy_m=pts + origin, alt_m=np.full(n, alt),
                      footprint_radius_m=np.full(n, camera.footprint_radius_m(alt)),
                      method=METHOD, status=status, notes=notes, yaw_deg=np.full(n, yaw))
