"""Line-of-sight visibility of ground cells from a camera vantage point (vectorised numpy).

Model (docs/terrain.md):

* The **ground** is the DEM's bilinear surface (or flat ground at ``ground_amsl_m``).
* A ground cell g is **seen** from p when it is inside the downward cone,
  ``hypot(g − p) ≤ (z_p − z_g)·tan(α/2)`` with ``z_p > z_g`` (eq. 5.6) — or, for a
  rectangular camera with rectangle footprints, inside its nadir pyramid at the vantage
  point's yaw (:class:`Pyramid`) — and the segment p→g is blocked neither by the terrain
  nor by an obstacle.
* **Terrain occlusion** is raster line of sight: the segment is sampled every ``step``
  (half a DEM post spacing) from the observer up to half a spacing before the target, and
  it is blocked where the bilinear ground rises above it.
* **Obstacles** are tested exactly, not rasterised: a prism (E_i = G_i, vertical walls) is
  the solid footprint × (−∞, top]; a frustum (E_i inside G_i, the same vertex count, side
  faces the quadrilaterals G_v G_v+1 E_v+1 E_v) is a stack of ``FRUSTUM_SLABS`` prisms,
  each with the cross-section of its *lower* level — a conservative envelope of the solid,
  so a certificate built on it never claims a point the true frustum hides. Touching a
  wall or a corner counts as blocked (conservative again). A segment meets a slab
  [z_lo, z_hi] iff its sub-segment at those heights has an end point in the polygon or
  crosses one of its edges.
* Obstacle tops stand on the highest DEM point of their footprint: top AMSL = that + height_m
  (the conservative reading of "height above the ground" on a slope).

Everything is in the terrain's local frame (x east, y north, metres); heights are AMSL
(or the DEM's datum) inside this module. Vantage altitudes come in AGL and are converted by
the callers with :func:`vantage_amsl_m`.
"""
from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.ops import unary_union

from .dem import Dem
from .model import Obstacle, Terrain

#: slabs per frustum obstacle (the envelope overestimates the side faces by ≤ 1/K of the offset)
FRUSTUM_SLABS = 8
#: rays × samples processed at once in the terrain test (bounds peak memory, ~16 MB/array)
_CHUNK_SAMPLES = 2_000_000
_EPS_M = 1e-9
#: the last terrain sample is this many post spacings before the target (its own facet)
_END_FRAC = 0.5


@dataclass(frozen=True, eq=False)
class Slab:
    """A horizontal slice of an obstacle: ``polygon`` × [z_lo_m, z_hi_m] (AMSL)."""

    polygon: Polygon
    z_lo_m: float
    z_hi_m: float
    e0: np.ndarray  # (E, 2) edge start points
    e1: np.ndarray  # (E, 2) edge end points
    bbox: tuple[float, float, float, float]
    obstacle_index: int


@dataclass(frozen=True, eq=False)
class Occluders:
    """What can block a ray: the ground surface and the obstacle slabs."""

    dem: Optional[Dem]
    ground_amsl_m: float
    slabs: tuple[Slab, ...]
    obstacle_tops_amsl_m: tuple[float, ...]
    footprints: tuple[Polygon, ...]

    def ground(self, x_m, y_m) -> np.ndarray:
        x = np.asarray(x_m, float)
        if self.dem is None:
            return np.full(x.shape, self.ground_amsl_m)
        return self.dem.elevation(x, np.asarray(y_m, float))


def _edges(poly: Polygon) -> tuple[np.ndarray, np.ndarray]:
    rings = [np.asarray(poly.exterior.coords)[:, :2]]
    rings += [np.asarray(r.coords)[:, :2] for r in poly.interiors]
    e0 = np.concatenate([r[:-1] for r in rings])
    e1 = np.concatenate([r[1:] for r in rings])
    return e0, e1


def _make_slab(poly: Polygon, z_lo: float, z_hi: float, k: int) -> Slab:
    e0, e1 = _edges(poly)
    shapely.prepare(poly)
    return Slab(polygon=poly, z_lo_m=z_lo, z_hi_m=z_hi, e0=e0, e1=e1,
                bbox=tuple(poly.bounds), obstacle_index=k)


def _ring_vertices(poly: Polygon) -> np.ndarray:
    c = np.asarray(poly.exterior.coords)[:-1, :2]
    if shapely.is_ccw(poly.exterior):
        return c
    return c[::-1]


def frustum_cross_sections(ob: Obstacle, k_slabs: int = FRUSTUM_SLABS) -> list[Polygon]:
    """Cross-sections at fractions s = 0, 1/K, …, (K−1)/K of the height (vertex-wise
    interpolation G_v + s·(E_v − G_v)); one polygon (the footprint) for a prism, or when
    the top face does not have the footprint's vertex count (then the prism G × top is
    used: conservative)."""
    if ob.top.equals(ob.footprint):
        return [ob.footprint]
    g = _ring_vertices(ob.footprint)
    e = _ring_vertices(ob.top)
    if len(g) != len(e):
        return [ob.footprint]
    # align the top ring's start with the footprint's nearest vertex to pair corners
    shift = int(np.argmin(np.hypot(*(e - g[0]).T)))
    e = np.roll(e, -shift, axis=0)
    out = []
    for k in range(k_slabs):
        s = k / k_slabs
        poly = Polygon((1 - s) * g + s * e)
        if not poly.is_valid:
            poly = shapely.make_valid(poly)
            poly = unary_union([p for p in getattr(poly, "geoms", [poly])
                                if p.geom_type == "Polygon"])
            if poly.geom_type != "Polygon":
                return [ob.footprint]
        out.append(poly)
    return out


def obstacle_top_amsl_m(ob: Obstacle, ground_fn) -> float:
    """Top of an obstacle AMSL: the highest ground under its footprint + height_m."""
    c = np.asarray(ob.footprint.exterior.coords)[:, :2]
    pts = np.vstack([c, np.asarray(ob.footprint.representative_point().coords)])
    return float(np.max(ground_fn(pts[:, 0], pts[:, 1]))) + float(ob.height_m)


def terrain_dem(terrain: Terrain, resolution_m: Optional[float] = None,
                margin_m: float = 50.0) -> Optional[Dem]:
    """The DEM behind ``terrain.elevation``: the Dem itself, or the function sampled on a
    grid (``dem_resolution_m`` or ``resolution_m``) around the region; None if flat."""
    if terrain.elevation is None:
        return None
    if isinstance(terrain.elevation, Dem):
        return terrain.elevation
    res = terrain.dem_resolution_m or resolution_m or 1.0
    xmin, ymin, xmax, ymax = terrain.region.bounds
    return Dem.from_function(terrain.elevation, (xmin - margin_m, ymin - margin_m,
                                                 xmax + margin_m, ymax + margin_m), res,
                             source=terrain.source)


def build_occluders(terrain: Terrain, *, k_slabs: int = FRUSTUM_SLABS,
                    resolution_m: Optional[float] = None) -> Occluders:
    """Occluders of a terrain: its DEM (if any) and the obstacles as slabs."""
    dem = terrain_dem(terrain, resolution_m)
    ground = (dem.elevation if dem is not None
              else (lambda x, y: np.full(np.shape(x), terrain.ground_amsl_m)))
    slabs: list[Slab] = []
    tops: list[float] = []
    for k, ob in enumerate(terrain.obstacles):
        top = obstacle_top_amsl_m(ob, ground)
        tops.append(top)
        sections = frustum_cross_sections(ob, k_slabs)
        base = top - float(ob.height_m)
        m = len(sections)
        for s_i, poly in enumerate(sections):
            z_lo = -math.inf if s_i == 0 else base + ob.height_m * s_i / m
            z_hi = top if m == 1 else base + ob.height_m * (s_i + 1) / m
            slabs.append(_make_slab(poly, z_lo, z_hi, k))
    return Occluders(dem=dem, ground_amsl_m=terrain.ground_amsl_m, slabs=tuple(slabs),
                     obstacle_tops_amsl_m=tuple(tops),
                     footprints=tuple(ob.footprint for ob in terrain.obstacles))


# -- ray tests -------------------------------------------------------------------------

def _segments_hit_polygon(ax, ay, bx, by, slab: Slab) -> np.ndarray:
    """2-D: does segment A→B meet the closed polygon (end point inside/on it, or any edge
    met, touching included)? Vectorised over segments."""
    ax, ay = np.ascontiguousarray(ax, float), np.ascontiguousarray(ay, float)
    bx, by = np.ascontiguousarray(bx, float), np.ascontiguousarray(by, float)
    # the edge test first, compiled (terrain/_los_kernels.py: the same sign and bounding-box
    # expressions as the (segments × edges) matrices it replaced, stopping at the first
    # edge); then shapely's end-point test for the segments that cross no edge (the same
    # "or" of both tests as before, in the cheaper order)
    from ._los_kernels import segments_cross_edges
    hit = np.zeros(len(ax), bool)
    segments_cross_edges(ax, ay, bx, by, np.arange(len(ax)), slab.e0, slab.e1, hit)
    rest = np.nonzero(~hit)[0]
    x0, y0, x1, y1 = slab.bbox
    for px, py in ((ax, ay), (bx, by)):
        if not len(rest):
            break
        # a point outside the polygon's bounds is not in it: only the others go to shapely
        qx, qy = px[rest], py[rest]
        box_in = (qx >= x0) & (qx <= x1) & (qy >= y0) & (qy <= y1)
        r = rest[box_in]
        if len(r):
            hit[r] = shapely.intersects_xy(slab.polygon, px[r], py[r])
            rest = rest[~hit[rest]]
    return hit


def blocked_by_obstacles(p: np.ndarray, gx, gy, gz, slabs: Sequence[Slab]) -> np.ndarray:
    """For segments p→(gx, gy, gz) (p above every g): True where an obstacle slab blocks."""
    px, py, pz = float(p[0]), float(p[1]), float(p[2])
    blocked = np.zeros(len(gx), bool)
    if not len(slabs) or not len(gx):
        return blocked
    gx = np.ascontiguousarray(gx, float)
    gy = np.ascontiguousarray(gy, float)
    gz = np.ascontiguousarray(gz, float)
    # per slab, the rays whose bounding box meets the slab's and their part within its
    # heights are found by a compiled loop (terrain/_los_kernels.py: the same comparisons
    # and clipped divisions as the numpy masks it replaced); the 2-D test stays here
    from ._los_kernels import slab_candidates
    idx = np.empty(len(gx), np.intp)
    t_a = np.empty(len(gx))
    t_b = np.empty(len(gx))
    for slab in slabs:
        bx0, by0, bx1, by1 = slab.bbox
        m = slab_candidates(px, py, pz, gx, gy, gz, float(bx0), float(by0), float(bx1),
                            float(by1), float(slab.z_lo_m), float(slab.z_hi_m), blocked,
                            idx, t_a, t_b)
        if not m:
            continue
        c, ta, tb = idx[:m].copy(), t_a[:m].copy(), t_b[:m].copy()
        ux, uy = gx[c] - px, gy[c] - py
        hit = _segments_hit_polygon(px + ta * ux, py + ta * uy, px + tb * ux, py + tb * uy, slab)
        blocked[c[hit]] = True
    return blocked


def blocked_by_terrain(p: np.ndarray, gx, gy, gz, dem: Dem, *,
                       step_m: Optional[float] = None) -> np.ndarray:
    """Raster line of sight over the DEM: True where the bilinear ground rises above the
    segment p→g somewhere between the observer and half a post spacing before g."""
    px, py, pz = float(p[0]), float(p[1]), float(p[2])
    gx = np.ascontiguousarray(gx, float)
    gy = np.ascontiguousarray(gy, float)
    gz = np.ascontiguousarray(gz, float)
    n = len(gx)
    blocked = np.zeros(n, bool)
    if n == 0:
        return blocked
    step = step_m if step_m is not None else 0.5 * dem.res_m
    d = np.hypot(gx - px, gy - py)
    end = d - _END_FRAC * dem.res_m          # last sampled horizontal distance
    # only the part of a segment below the highest post of the window can be blocked:
    # it starts at horizontal distance s0 = d·(z_p − z_max)/(z_p − z_g) (the segment
    # descends monotonically from the observer to the target)
    zmax = dem.max_within_m(px, py, float(d.max()) if n else 0.0)
    s0 = np.where(pz > zmax, d * (pz - zmax) / np.maximum(pz - gz, _EPS_M), 0.0)
    k0 = np.maximum(1, np.floor(s0 / step).astype(np.intp))      # first sample index
    k1 = np.floor(np.maximum(end, 0.0) / step).astype(np.intp)   # last sample index
    todo = np.nonzero((end > 0) & (k1 >= k0))[0]
    if not len(todo):
        return blocked
    # the per-sample loop is compiled (terrain/_los_kernels.py): the same expressions as
    # the (rays × samples) numpy matrices it replaced, stopping at a ray's first block
    from ._los_kernels import terrain_blocked
    terrain_blocked(px, py, pz, gx, gy, gz, d, k0, k1, todo, float(step), dem.z_m,
                    float(dem.x0_m), float(dem.y0_m), float(dem.res_m), blocked)
    return blocked


def in_cone(p: np.ndarray, gx, gy, gz, tan_half: float) -> np.ndarray:
    """Inside the downward cone of full angle α (tan_half = tan(α/2)), eq. 5.6."""
    h = float(p[2]) - gz
    r = np.hypot(gx - float(p[0]), gy - float(p[1]))
    return (h > 0) & (r <= h * tan_half * (1 + 1e-12) + 1e-12)


@dataclass(frozen=True)
class Pyramid:
    """The field of view of a nadir rectangular camera: the downward pyramid of half-angle
    tangents ``tan_across`` (half the footprint width per metre of height, across the yaw)
    and ``tan_along`` (half its height per metre, along the yaw), yawed by ``yaw_deg``
    (compass degrees, clockwise from north: the direction the top of the image faces), as
    the flat rectangles of :mod:`plan_survey.mission.coverage.rect` are."""

    tan_across: float
    tan_along: float
    yaw_deg: float

    @property
    def reach_tan(self) -> float:
        """Horizontal reach per metre of height: half the footprint's diagonal."""
        return math.hypot(self.tan_across, self.tan_along)

    def local_uv(self, dx, dy) -> tuple[np.ndarray, np.ndarray]:
        """Offsets (dx east, dy north) in the camera's axes: u across (right), v along."""
        psi = math.radians(self.yaw_deg)
        c, s = math.cos(psi), math.sin(psi)
        return dx * c - dy * s, dx * s + dy * c


def in_pyramid(p: np.ndarray, gx, gy, gz, pyr: Pyramid) -> np.ndarray:
    """Inside the downward pyramid of ``pyr`` from p: |u| ≤ h·tan_across and
    |v| ≤ h·tan_along (u, v the horizontal offset in the camera's axes, h = z_p − z_g > 0)."""
    h = float(p[2]) - gz
    u, v = pyr.local_uv(gx - float(p[0]), gy - float(p[1]))
    return ((h > 0) & (np.abs(u) <= h * pyr.tan_across * (1 + 1e-12) + 1e-12)
            & (np.abs(v) <= h * pyr.tan_along * (1 + 1e-12) + 1e-12))


def robust_in_pyramid(p: np.ndarray, gx, gy, gz, pyr: Pyramid, delta_m: float) -> np.ndarray:
    """Inside the pyramid from *every* camera position q = p + b, |b| ≤ δ (same yaw).

    Per axis, with t the half-angle tangent: |u − b_u| ≤ (h + b_z)·t for every such b iff
    |u| + δ·√(1 + t²) ≤ h·t (the worst b is δ·(±1, −t)/√(1 + t²) in the (u, z) plane), so
    the test is exact, not only sufficient."""
    h = float(p[2]) - gz
    u, v = pyr.local_uv(gx - float(p[0]), gy - float(p[1]))
    ta, tv = pyr.tan_across, pyr.tan_along
    return ((np.abs(u) + delta_m * math.sqrt(1.0 + ta * ta) <= h * ta)
            & (np.abs(v) + delta_m * math.sqrt(1.0 + tv * tv) <= h * tv))


def visible(p: np.ndarray, gx, gy, gz, occ: Occluders, tan_half: float, *,
            step_m: Optional[float] = None, delta_m: float = 0.0,
            pyramid: Optional[Pyramid] = None) -> np.ndarray:
    """Seen from p (x, y, z AMSL): inside the cone (or, given ``pyramid``, inside the
    rectangular camera's pyramid; ``tan_half`` is then unused) and not occluded. Vectorised
    over g.

    With ``delta_m`` > 0, seen from *every* camera position within ``delta_m`` of p
    (the δ-robust tests below :func:`robust_in_cone`)."""
    gx = np.asarray(gx, float)
    gy = np.asarray(gy, float)
    gz = np.asarray(gz, float)
    robust = delta_m > 0.0
    if pyramid is not None:
        seen = (robust_in_pyramid(p, gx, gy, gz, pyramid, delta_m) if robust
                else in_pyramid(p, gx, gy, gz, pyramid))
    else:
        seen = (robust_in_cone(p, gx, gy, gz, tan_half, delta_m) if robust
                else in_cone(p, gx, gy, gz, tan_half))
    idx = np.nonzero(seen)[0]
    if len(idx) and occ.slabs:
        # blocked from p is blocked from its ball: the cheap point test goes first
        b = blocked_by_obstacles(p, gx[idx], gy[idx], gz[idx], occ.slabs)
        seen[idx[b]] = False
        idx = idx[~b]
        if robust and len(idx):
            b = robust_blocked_by_obstacles(p, gx[idx], gy[idx], gz[idx], occ.slabs, delta_m)
            seen[idx[b]] = False
            idx = idx[~b]
    if len(idx) and occ.dem is not None:
        b = (robust_blocked_by_terrain(p, gx[idx], gy[idx], gz[idx], occ.dem, delta_m,
                                       step_m=step_m) if robust
             else blocked_by_terrain(p, gx[idx], gy[idx], gz[idx], occ.dem, step_m=step_m))
        seen[idx[b]] = False
    return seen


# -- δ-robust visibility ------------------------------------------------------------------
#
# A camera that takes its picture anywhere within δ of the vantage point p (a ball B(p, δ))
# must still see the cell g. For q ∈ B(p, δ) write q = p + b, |b| ≤ δ, and the segment
# q→g as g + μ(q − g), μ ∈ [0, 1] (μ = 0 at the cell). Its point at μ is
# g + μ(p − g) + μb: horizontally within μδ of s(μ) = g + μ(p − g) (the 2-D segment g→p),
# and at height z_g + μ(z_p − z_g + b_z) ≥ z_g + μ(D − δ), D = z_p − z_g. The tests below
# are sufficient conditions for every such segment being clear (proofs in the docstrings);
# they are exact geometry (the terrain test, too, with the point test's convention that the
# cell's own facet, half a post spacing around it, is not tested).


#: near the cell the terrain test's intervals grow geometrically, each κ·(its distance) long
_ROBUST_KAPPA = 0.125

_SLOPE_BOUNDS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def robust_in_cone(p: np.ndarray, gx, gy, gz, tan_half: float, delta_m: float) -> np.ndarray:
    """Inside the cone of *every* camera position within δ of p: the horizontal distance
    grows by at most δ and the height drops by at most δ, so
    ``r + δ ≤ (h − δ)·tan(α/2)`` (with h > δ) is sufficient (and tight for the ball)."""
    h = float(p[2]) - gz
    r = np.hypot(gx - float(p[0]), gy - float(p[1]))
    return (h > delta_m) & (r + delta_m <= (h - delta_m) * tan_half * (1 + 1e-12))


def robust_blocked_by_obstacles(p: np.ndarray, gx, gy, gz, slabs: Sequence[Slab],
                                delta_m: float) -> np.ndarray:
    """True where some segment q→g, q within δ of p, may meet an obstacle slab.

    Proven sufficient for "clear": a segment point at parameter μ (see above) is inside the
    slab's heights [z_lo, z_hi] only for μ ∈ [μ_lo, μ_hi] = [(z_lo − z_g)/(D + δ),
    (z_hi − z_g)/(D − δ)] ∩ [0, 1], and lies horizontally in the disk (s(μ), μδ) around the
    2-D segment point s(μ). The slab is clear when no such disk meets the polygon: the
    centre segment misses it (shapely) and no disk meets one of its edges
    (:func:`_disks_meet_edges`, a convex minimisation per edge with a conservative error
    bound); touching counts as blocked. Needs D > δ (:func:`robust_in_cone`)."""
    gx = np.asarray(gx, float)
    gy = np.asarray(gy, float)
    gz = np.asarray(gz, float)
    px, py, pz = float(p[0]), float(p[1]), float(p[2])
    blocked = np.zeros(len(gx), bool)
    if not len(slabs) or not len(gx):
        return blocked
    d = delta_m
    sxmin = np.minimum(gx, px) - d
    sxmax = np.maximum(gx, px) + d
    symin = np.minimum(gy, py) - d
    symax = np.maximum(gy, py) + d
    D = pz - gz
    ux, uy = px - gx, py - gy
    for slab in slabs:
        bx0, by0, bx1, by1 = slab.bbox
        cand = (~blocked & (sxmax >= bx0) & (sxmin <= bx1) & (symax >= by0) & (symin <= by1)
                & (gz <= slab.z_hi_m))
        if not cand.any():
            continue
        c = np.nonzero(cand)[0]
        Dc = np.maximum(D[c] - d, _EPS_M)
        mu_hi = np.clip((slab.z_hi_m - gz[c]) / Dc, 0.0, 1.0)
        mu_lo = (np.zeros(len(c)) if slab.z_lo_m == -math.inf
                 else np.clip((slab.z_lo_m - gz[c]) / (D[c] + d), 0.0, 1.0))
        live = mu_lo <= mu_hi
        c, mu_lo, mu_hi = c[live], mu_lo[live], mu_hi[live]
        if not len(c):
            continue
        # quick reject: a sub-segment that misses the polygon grown by δ (mitred: a superset
        # of the round growth) is farther than δ ≥ μ_b·δ from it
        grown = _grown_slab(slab, d)
        near = _segments_hit_polygon(gx[c] + mu_lo * ux[c], gy[c] + mu_lo * uy[c],
                                     gx[c] + mu_hi * ux[c], gy[c] + mu_hi * uy[c], grown)
        c, mu_lo, mu_hi = c[near], mu_lo[near], mu_hi[near]
        if not len(c):
            continue
        # second reject: the whole sub-segment farther than μ_hi·δ from the polygon
        seg = np.empty((len(c), 2, 2))
        seg[:, 0, 0] = gx[c] + mu_lo * ux[c]
        seg[:, 0, 1] = gy[c] + mu_lo * uy[c]
        seg[:, 1, 0] = gx[c] + mu_hi * ux[c]
        seg[:, 1, 1] = gy[c] + mu_hi * uy[c]
        lines = shapely.linestrings(seg)
        near = shapely.dwithin(slab.polygon, lines, mu_hi * d + 1e-9)
        c, mu_lo, mu_hi, lines = c[near], mu_lo[near], mu_hi[near], lines[near]
        if not len(c):
            continue
        # the centre segment itself meets the polygon: blocked
        hit = shapely.intersects(slab.polygon, lines)
        rest = np.nonzero(~hit)[0]
        if len(rest):
            hit[rest] = _disks_meet_edges(gx[c[rest]], gy[c[rest]], ux[c[rest]],
                                          uy[c[rest]], mu_lo[rest], mu_hi[rest], d, slab)
        blocked[c[hit]] = True
    return blocked


_GROWN: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
#: golden-section steps of :func:`_disks_meet_edges` (the bracket shrinks to 0.618^K)
_SEARCH_STEPS = 20
_GOLD = (math.sqrt(5.0) - 1.0) / 2.0


def _disks_meet_edges(gx, gy, ux, uy, mu_lo, mu_hi, delta_m: float, slab: Slab) -> np.ndarray:
    """Does some disk (g + μu, μδ), μ ∈ [μ_lo, μ_hi], meet an edge of the slab's polygon?

    For an edge e, φ(μ) = dist(g + μu, e) − μδ is convex in μ (the distance from a point
    moving on a line to a convex set is convex), so a golden-section search finds its minimum; the
    answer is "yes" when the minimum found is within the search's error bound (the bracket
    left × the slope bound |u| + δ) of 0, i.e. conservatively. Over rays (arrays)."""
    # compiled (terrain/_los_kernels.py): per ray and edge the same golden-section steps
    # and expressions as the (rays × edges) numpy matrices it replaced, stopping at the
    # first edge met
    from ._los_kernels import disks_meet_edges
    out = np.zeros(len(gx), bool)
    disks_meet_edges(np.ascontiguousarray(gx, float), np.ascontiguousarray(gy, float),
                     np.ascontiguousarray(ux, float), np.ascontiguousarray(uy, float),
                     np.ascontiguousarray(mu_lo, float), np.ascontiguousarray(mu_hi, float),
                     float(delta_m), slab.e0, slab.e1, _SEARCH_STEPS, _GOLD, out)
    return out


def _grown_slab(slab: Slab, r_m: float) -> Slab:
    """``slab`` with its polygon grown by ``r_m`` (mitre joins), cached per slab."""
    cache = _GROWN.setdefault(slab, {})
    if r_m not in cache:
        poly = slab.polygon.buffer(r_m, join_style="mitre", mitre_limit=10.0)
        cache[r_m] = _make_slab(poly, slab.z_lo_m, slab.z_hi_m, slab.obstacle_index)
    return cache[r_m]


def dem_slope_bound(dem: Dem, radius_m: float) -> np.ndarray:
    """(ny−1, nx−1): for each DEM cell, an upper bound of the bilinear ground's gradient
    norm over every cell within ``radius_m`` of it (so over any disk of that radius around
    a point of the cell). Per cell, |∂z/∂x| ≤ max of its two x-edge differences / res and
    likewise in y (the bilinear derivatives interpolate the edge differences)."""
    k = int(math.ceil(radius_m / dem.res_m)) + 1
    key = (round(radius_m, 9), k)
    cache = _SLOPE_BOUNDS.setdefault(dem, {})
    if key in cache:
        return cache[key]
    z = dem.z_m
    gxc = np.maximum(np.abs(z[:-1, 1:] - z[:-1, :-1]), np.abs(z[1:, 1:] - z[1:, :-1]))
    gyc = np.maximum(np.abs(z[1:, :-1] - z[:-1, :-1]), np.abs(z[1:, 1:] - z[:-1, 1:]))
    lip = np.hypot(gxc, gyc) / dem.res_m
    out = lip.copy()
    for axis in (0, 1):                      # separable square max filter of half-width k
        src = out
        out = src.copy()
        n = src.shape[axis]
        for s in range(1, k + 1):
            if s >= n:
                break
            lo = [slice(None)] * 2
            hi = [slice(None)] * 2
            lo[axis], hi[axis] = slice(0, n - s), slice(s, n)
            out[tuple(lo)] = np.maximum(out[tuple(lo)], src[tuple(hi)])
            out[tuple(hi)] = np.maximum(out[tuple(hi)], src[tuple(lo)])
    cache[key] = out
    return out


def robust_blocked_by_terrain(p: np.ndarray, gx, gy, gz, dem: Dem, delta_m: float, *,
                              step_m: Optional[float] = None) -> np.ndarray:
    """:func:`blocked_by_terrain` for every camera position within δ of p, without gaps.

    Proven for the bilinear ground, with the point test's convention that the ground within
    half a post spacing (horizontally) of the cell is its own facet and is not tested. The
    segments from B(p, δ) are cut into μ-intervals [a, b], from μ = (res/2)/(d + δ)
    (d = |p − g| horizontally: below it every segment is within res/2 of g) to 1, of
    horizontal length κ·μ·d near the cell (the clearance there shrinks with μ) and at most
    ``step`` (half a post spacing) along s. Over an interval the segments pass no
    lower than z_g + a(D − δ) (heights grow with μ) and within h + bδ of the interval's
    mid-point s_m horizontally (h its half length), where the ground is at most
    ground(s_m) + (h + bδ)·L, L the slope bound of :func:`dem_slope_bound` around s_m. The
    interval is clear when that bound is below the lowest segment height."""
    px, py, pz = float(p[0]), float(p[1]), float(p[2])
    gx = np.asarray(gx, float)
    gy = np.asarray(gy, float)
    gz = np.asarray(gz, float)
    n = len(gx)
    blocked = np.zeros(n, bool)
    if n == 0:
        return blocked
    step = step_m if step_m is not None else 0.5 * dem.res_m
    lip = dem_slope_bound(dem, delta_m + step)
    ny, nx = lip.shape
    d = np.maximum(np.hypot(gx - px, gy - py), _EPS_M)
    low = np.maximum(pz - gz - delta_m, _EPS_M)            # D − δ
    zmax = dem.max_within_m(px, py, float(d.max())) + (step + delta_m) * float(lip.max())
    mu0 = np.minimum(1.0, _END_FRAC * dem.res_m / (d + delta_m))
    mu_top = np.minimum(1.0, (zmax - gz) / low)            # above it no interval can block
    # interval ends: geometric (length κ·μ·d) near the cell, where the clearance is small,
    # then every `step`
    kappa = _ROBUST_KAPPA
    n_geo = np.ceil(np.log(np.maximum(step / (kappa * mu0 * d), 1.0))
                    / math.log1p(kappa)).astype(np.intp)
    mu_geo = np.minimum(mu0 * (1.0 + kappa) ** n_geo, 1.0)
    dmu = step / d
    n_uni = np.ceil(np.maximum(mu_top - mu_geo, 0.0) / dmu).astype(np.intp)
    n_geo_live = np.where(mu0 < mu_top, np.minimum(n_geo, np.ceil(
        np.log(np.maximum(mu_top / mu0, 1.0)) / math.log1p(kappa)).astype(np.intp) + 1), 0)
    count = np.where(mu0 < mu_top, n_geo_live + n_uni, 0)
    todo = np.nonzero(count > 0)[0]
    if not len(todo):
        return blocked
    order = todo[np.argsort(count[todo], kind="stable")]
    m = max(1, _CHUNK_SAMPLES // int(count[todo].max()))
    for i in range(0, len(order), m):
        ii = order[i:i + m]
        kk = int(count[ii].max())
        k = np.arange(kk + 1)[None, :]
        ng = n_geo[ii, None]
        ends = np.where(k <= ng, mu0[ii, None] * (1.0 + kappa) ** np.minimum(k, ng),
                        mu_geo[ii, None] + (k - ng) * dmu[ii, None])
        ends = np.minimum(ends, 1.0)
        a, b = ends[:, :-1], ends[:, 1:]
        valid = (np.arange(kk)[None, :] < count[ii, None]) & (a < mu_top[ii, None]) & (b > a)
        mid = 0.5 * (a + b)
        sx = gx[ii, None] + mid * (px - gx[ii, None])
        sy = gy[ii, None] + mid * (py - gy[ii, None])
        half = 0.5 * (b - a) * d[ii, None]
        ci = np.clip(((sx - dem.x0_m) / dem.res_m).astype(np.intp), 0, nx - 1)
        cj = np.clip(((sy - dem.y0_m) / dem.res_m).astype(np.intp), 0, ny - 1)
        ground = dem.elevation(sx, sy) + (half + b * delta_m) * lip[cj, ci]
        ray = gz[ii, None] + a * low[ii, None]
        blocked[ii] = np.any(valid & (ground > ray + 1e-6), axis=1)
    return blocked


# -- ground cells -----------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class CellGrid:
    """Ground cells to be seen: centres on a square lattice ``x0 + i·res``, ``y0 + j·res``.

    ``x_m, y_m, z_m`` (N,) are the centres and their ground elevation; ``index_map[j, i]`` is
    the cell number or −1 (not part of the region), for windowing by slices.
    """

    x_m: np.ndarray
    y_m: np.ndarray
    z_m: np.ndarray
    res_m: float
    x0_m: float
    y0_m: float
    index_map: np.ndarray
    z_min_m: float = 0.0  # lowest cell ground: the widest possible cone footprint

    def __len__(self) -> int:
        return len(self.x_m)

    def window(self, cx: float, cy: float, r: float) -> np.ndarray:
        """Cell numbers whose centre is within ``r`` of (cx, cy)."""
        ny, nx = self.index_map.shape
        i0 = max(0, int(math.floor((cx - r - self.x0_m) / self.res_m)))
        i1 = min(nx - 1, int(math.ceil((cx + r - self.x0_m) / self.res_m)))
        j0 = max(0, int(math.floor((cy - r - self.y0_m) / self.res_m)))
        j1 = min(ny - 1, int(math.ceil((cy + r - self.y0_m) / self.res_m)))
        if i1 < i0 or j1 < j0:
            return np.zeros(0, np.intp)
        sub = self.index_map[j0:j1 + 1, i0:i1 + 1].ravel()
        sub = sub[sub >= 0]
        near = np.hypot(self.x_m[sub] - cx, self.y_m[sub] - cy) <= r + 1e-9
        return sub[near]


def surveyed_region(terrain: Terrain):
    """The ground to be seen: the areas minus the obstacle footprints (A of §5.3.2.1)."""
    region = terrain.region
    if terrain.obstacles:
        region = region.difference(unary_union([ob.footprint for ob in terrain.obstacles]))
    return region


def default_resolution_m(terrain: Terrain, region=None) -> float:
    """The certificate's stated resolution: the DEM post spacing, refined to
    √(A/20000) when the area holds fewer than 20 000 DEM posts; on flat ground √(A/40000),
    within [0.05 m, 10 m]."""
    region = surveyed_region(terrain) if region is None else region
    a = max(region.area, 1e-6)
    flat = min(10.0, max(0.05, math.sqrt(a / 40_000.0)))
    if terrain.elevation is None:
        return flat
    dem_res = terrain.dem_resolution_m
    if dem_res is None and isinstance(terrain.elevation, Dem):
        dem_res = terrain.elevation.res_m
    if dem_res is None:
        return flat
    return float(min(dem_res, max(0.05, math.sqrt(a / 20_000.0))))


def cell_grid(terrain: Terrain, resolution_m: Optional[float] = None, *, region=None,
              occ: Optional[Occluders] = None) -> CellGrid:
    """Cells of the surveyed region at ``resolution_m`` (default :func:`default_resolution_m`).

    On a DEM at its own resolution the cells are the DEM posts (no interpolation in the
    targets); otherwise the lattice starts half a cell inside the region's bounds.
    """
    region = surveyed_region(terrain) if region is None else region
    if region.is_empty:  # the loader refuses this; a Terrain built by hand may not
        from ..errors import InputError
        raise InputError(terrain.source or "terrain", "nothing is left to survey: obstacle "
                         "footprints cover the whole area")
    res = float(resolution_m or default_resolution_m(terrain, region))
    occ = occ or build_occluders(terrain)
    xmin, ymin, xmax, ymax = region.bounds
    dem = occ.dem
    if dem is not None and abs(res - dem.res_m) < 1e-9 * dem.res_m:
        x0 = dem.x0_m + math.ceil((xmin - dem.x0_m) / res - 1e-9) * res
        y0 = dem.y0_m + math.ceil((ymin - dem.y0_m) / res - 1e-9) * res
    else:
        x0, y0 = xmin + res / 2, ymin + res / 2
    nx = max(1, int(math.floor((xmax - x0) / res + 1e-9)) + 1)
    ny = max(1, int(math.floor((ymax - y0) / res + 1e-9)) + 1)
    gx, gy = np.meshgrid(x0 + res * np.arange(nx), y0 + res * np.arange(ny))
    shapely.prepare(region)
    inside = shapely.contains_xy(region, gx, gy)
    index_map = np.full(inside.shape, -1, np.intp)
    index_map[inside] = np.arange(int(inside.sum()))
    x = gx[inside]
    y = gy[inside]
    z = occ.ground(x, y)
    return CellGrid(x_m=x, y_m=y, z_m=z, res_m=res, x0_m=x0, y0_m=y0, index_map=index_map,
                    z_min_m=float(z.min()) if len(z) else 0.0)


def vantage_amsl_m(xy_m: np.ndarray, alt_agl_m: np.ndarray, occ: Occluders) -> np.ndarray:
    """(n, 3) x, y, z AMSL of vantage points given AGL altitudes above the ground beneath
    (terrain, not roofs)."""
    xy = np.asarray(xy_m, float).reshape(-1, 2)
    z = occ.ground(xy[:, 0], xy[:, 1]) + np.asarray(alt_agl_m, float).reshape(-1)
    return np.column_stack([xy, z])


def cells_seen_from(p_amsl: np.ndarray, grid: CellGrid, occ: Occluders, tan_half: float,
                    *, step_m: Optional[float] = None, delta_m: float = 0.0,
                    pyramid: Optional[Pyramid] = None) -> np.ndarray:
    """Cell numbers seen from p (x, y, z AMSL): windowed to the cone's (or the pyramid's)
    largest footprint. ``delta_m`` > 0: seen from every camera position within δ of p
    (:func:`visible`); ``pyramid``: a rectangular camera's field of view instead of the
    cone."""
    reach = pyramid.reach_tan if pyramid is not None else tan_half
    r = max(0.0, (float(p_amsl[2]) - grid.z_min_m) * reach)
    idx = grid.window(float(p_amsl[0]), float(p_amsl[1]), r)
    if not len(idx):
        return idx
    ok = visible(p_amsl, grid.x_m[idx], grid.y_m[idx], grid.z_m[idx], occ, tan_half,
                 step_m=step_m, delta_m=delta_m, pyramid=pyramid)
    return idx[ok]
