"""Rectangular lattice of vantage points for a rectangular camera on flat, open ground.

The footprint of a nadir camera is a W·h/F × H·h/F rectangle (sensor W × H, focal F, height
h), its top edge facing the vehicle's yaw ψ. Rectangles of one size and yaw tile the plane on
a rectangular lattice with those spacings, so the lattice points whose rectangle meets the
area see all of it. The generator, as the hexagonal one (:mod:`.lattice`):

1. **Lattice search**: for each candidate yaw (the one given, else 0°, 90° and the directions
   of the area's longest edges, either rectangle axis along the edge) random offsets plus
   offsets aligned with the area's extent in the rotated frame; fewest rectangles meeting the
   area wins (ties: the first). **Strip covers** compete with it: the area is cut into
   strips one footprint high (or, the other way, one footprint wide), and each strip gets
   its own optimal 1-D cover — the strip ∩ area projects onto the strip's axis as a union
   of intervals, covered greedily from the left by footprint-long segments (the classic
   optimal interval cover), so each row has its own offset; searched over the strip
   offset, both strip directions and yaws every :data:`YAW_STEP_DEG` as well as the
   candidate yaws above. A strip cover is never worse than the lattice at the same yaw
   and row offset (the lattice's rectangles meeting a strip cover its projection too).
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

**Speed, same results.** The searches only need counts, and most of GEOS's work went into
counting: the numba kernels of :mod:`._rect_kernels` count each strip's cover on a slightly
thinner (and eroded) and a slightly thicker strip, and a lattice rectangle's meeting the
area on a shrunk and a grown copy; where the two agree that is GEOS's answer (the count is
monotone in the covered set), and GEOS decides the rest. GEOS still builds every cover that
is kept (the ranked strip covers, the dynamic programme's chosen strips) and does the
prune's removals, so the points are GEOS's, bit for bit; ``geos_only=True`` on the search
steps is the reference (bench/check_rect_identical.py compares the whole generator against
the revision before this).
"""
from __future__ import annotations

import functools
import math
import time

import numpy as np
import shapely
from shapely.ops import nearest_points, unary_union

from ...models import Camera, Limits
from ...terrain.checks import allowed_positions
from ...terrain.model import Terrain
from ..coverage.rect import rectangle_corners_m, rectangles
from ..types import PlannerStatus, VantageSet

PLAN_SHRINK = 1e-6
METHOD = "rect-lattice"
#: yaws of the strip-cover search without a given yaw: every this many degrees in [0, 180)
YAW_STEP_DEG = 5.0
#: strip offsets tried per yaw and direction (plus the two aligned with the area's extent)
STRIP_OFFSETS = 12
#: the strip boundaries' grid in the dynamic programme: this many steps per pitch
DP_SUBSTEPS = 12
#: (yaw, direction) pairs refined by the dynamic programme, best fixed-pitch counts first
DP_CONFIGS = 6
#: starting sets carried through moves, repair and prune (the fewest after them wins)
FINISH_CANDIDATES = 6
#: the fast strip counts' bracket (:mod:`._rect_kernels`): strips and intervals thinned and
#: thickened by this times the region's coordinate scale (max |coordinate|, at least 1 m)
BRACKET_REL = 1e-9


def _rotated(region, yaw_deg: float, swap: bool):
    """The region in the footprint's frame (u across, v along the yaw), or (v, u) if swap."""
    psi = math.radians(yaw_deg)
    c, s_ = math.cos(psi), math.sin(psi)

    def f(xy):
        u = xy[:, 0] * c - xy[:, 1] * s_
        v = xy[:, 0] * s_ + xy[:, 1] * c
        return np.column_stack([v, u] if swap else [u, v])
    return shapely.transform(region, f)


def _interval_cover(intervals: np.ndarray, length: float) -> list[float]:
    """Starts of the fewest segments of ``length`` covering the union of closed
    ``intervals`` (k, 2): greedy from the left (optimal: each segment starts at the leftmost
    point not yet covered)."""
    if not len(intervals):
        return []
    iv = intervals[np.argsort(intervals[:, 0], kind="stable")]
    starts = []
    covered = -math.inf
    for a, b in iv:
        if b <= covered:
            continue
        s = max(a, covered)
        while True:
            starts.append(s)
            covered = s + length
            if covered >= b:
                break
            s = covered
    return starts


def strip_cover(region, camera: Camera, alt_m: float, yaw_deg: float, offset: float,
                swap: bool) -> np.ndarray:
    """Centres (world frame) of a strip cover at ``yaw_deg``: strips along the footprint's
    u axis (across the yaw), one footprint height apart with the first centred at
    ``offset`` (in the rotated frame), each covered by :func:`_interval_cover`; ``swap``:
    strips along v, one footprint width apart. Pitches are 3e-6 below the footprint so the
    planning rectangles (1e-6 below) overlap their neighbours."""
    w, h = camera.stitch_footprint_size_m(alt_m)
    pu, pv = w * (1.0 - 3 * PLAN_SHRINK), h * (1.0 - 3 * PLAN_SHRINK)
    along, pitch = (pv, pu) if swap else (pu, pv)     # segment length, strip pitch
    r = _rotated(region, yaw_deg, swap)
    xmin, ymin, xmax, ymax = r.bounds
    k0 = math.floor((ymin - offset) / pitch + 0.5)
    k1 = math.ceil((ymax - offset) / pitch - 0.5)
    ys = offset + pitch * np.arange(k0, k1 + 1)
    strips = shapely.box(xmin - 1.0, ys - pitch / 2, xmax + 1.0, ys + pitch / 2)
    parts, idx = shapely.get_parts(shapely.intersection(strips, r), return_index=True)
    keep = shapely.area(parts) > 0.0
    parts, idx = parts[keep], idx[keep]
    b = shapely.bounds(parts)
    cu, cv = [], []
    for k in np.unique(idx):
        sel = idx == k
        for s in _interval_cover(b[sel][:, [0, 2]], along):
            cu.append(s + along / 2)
            cv.append(ys[k])
    return _strip_frame_to_local(cu, cv, swap, yaw_deg)


def _strip_frame_to_local(along_m, across_m, swap: bool, yaw_deg: float) -> np.ndarray:
    """Footprint centres given in the strips' frame (``along_m`` along the strips,
    ``across_m`` across them; swapped when the strips run along the yawed y axis) as (k, 2)
    local x, y metres; yaw clockwise from north, degrees."""
    if len(along_m) == 0:
        return np.empty((0, 2))
    a, bb = np.asarray(along_m, float), np.asarray(across_m, float)
    u, v = (bb, a) if swap else (a, bb)
    psi = math.radians(yaw_deg)
    right = np.array([math.cos(psi), -math.sin(psi)])
    fwd = np.array([math.sin(psi), math.cos(psi)])
    return np.outer(u, right) + np.outer(v, fwd)


def _strip_counts(r, along: float, lo, hi) -> tuple[np.ndarray, list]:
    """For strips [lo_k, hi_k] (rotated frame r, strips along x): the greedy cover count of
    each and its segment starts."""
    xmin, _, xmax, _ = r.bounds
    strips = shapely.box(xmin - 1.0, lo, xmax + 1.0, hi)
    parts, idx = shapely.get_parts(shapely.intersection(strips, r), return_index=True)
    keep = shapely.area(parts) > 0.0
    parts, idx = parts[keep], idx[keep]
    b = shapely.bounds(parts)
    counts = np.zeros(len(lo), np.intp)
    starts: list = [[] for _ in range(len(lo))]
    order = np.argsort(idx, kind="stable")
    idx, b = idx[order], b[order]
    cuts = np.flatnonzero(np.diff(idx)) + 1
    for grp, bb in zip(np.split(idx, cuts), np.split(b, cuts)):
        if len(grp):
            st = _interval_cover(bb[:, [0, 2]], along)
            counts[grp[0]] = len(st)
            starts[grp[0]] = st
    return counts, starts


def _edges(r) -> tuple:
    """(x0, y0, x1, y1, scale): the edges of every ring of polygon(s) ``r`` as arrays, and
    its coordinate scale (max |coordinate|, at least 1 m)."""
    rings = shapely.get_rings(shapely.get_parts(r))
    c, idx = shapely.get_coordinates(rings, return_index=True)
    same = idx[1:] == idx[:-1]
    p, q = c[:-1][same], c[1:][same]
    scale = max(1.0, float(np.abs(c).max())) if len(c) else 1.0
    return (np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1]),
            np.ascontiguousarray(q[:, 0]), np.ascontiguousarray(q[:, 1]), scale)


@functools.lru_cache(maxsize=8)
def _eroded_from_wkb(wkb: bytes):
    g = shapely.from_wkb(wkb)
    c = shapely.get_coordinates(g)
    scale = max(1.0, float(np.abs(c).max())) if len(c) else 1.0
    return g.buffer(-BRACKET_REL * scale)


def _bracket_edges(region, yaw_deg: float, swap: bool) -> tuple:
    """(r, edges): the region in the strips' frame (:func:`_rotated`) and the kernels' view
    of it, (thick edges, thin edges, eps): the edges of r, the edges of r eroded by
    :data:`BRACKET_REL` × the region's coordinate scale (a point of the eroded region has a
    disc of that radius in the region, so a positive area there is one GEOS sees; slivers
    thinner than GEOS's rounding are not), and the bracket's margin."""
    r = _rotated(region, yaw_deg, swap)
    thick = _edges(r)
    thin = _edges(_rotated(_eroded_from_wkb(shapely.to_wkb(region)), yaw_deg, swap))
    return r, (thick[:4], thin[:4], BRACKET_REL * thick[4])


def _strip_counts_fast(r, edges, along: float, lo, hi) -> np.ndarray:
    """The counts of :func:`_strip_counts` (GEOS), without GEOS where the kernel's bracket
    decides them: a strip whose thinner and thicker versions get the same greedy count has
    that count (the count is monotone in the covered set); GEOS counts the others.
    ``edges``: :func:`_bracket_edges`."""
    from ._rect_kernels import strip_count_bracket
    lo = np.ascontiguousarray(lo, float)
    hi = np.ascontiguousarray(hi, float)
    thick, thin, eps = edges
    a, b = strip_count_bracket(*thin, *thick, lo, hi, float(along), eps)
    counts = a.astype(np.intp)
    undecided = np.flatnonzero(a != b)
    if len(undecided):
        counts[undecided] = _strip_counts(r, along, lo[undecided], hi[undecided])[0]
    return counts


def _offset_counts(r, edges, along: float, pitch: float, offsets) -> list[int]:
    """Point counts of :func:`strip_cover` on the rotated region ``r`` at each strip offset
    (one kernel call for all of them); ``edges``: :func:`_bracket_edges`."""
    _, ymin, _, ymax = r.bounds
    ys_all, which = [], []
    for m, offset in enumerate(offsets):
        k0 = math.floor((ymin - offset) / pitch + 0.5)
        k1 = math.ceil((ymax - offset) / pitch - 0.5)
        ys = offset + pitch * np.arange(k0, k1 + 1)
        ys_all.append(ys)
        which.append(np.full(len(ys), m))
    ys, which = np.concatenate(ys_all), np.concatenate(which)
    counts = _strip_counts_fast(r, edges, along, ys - pitch / 2, ys + pitch / 2)
    return [int(c) for c in np.bincount(which, weights=counts, minlength=len(offsets))]


def dp_strip_cover(region, camera: Camera, alt_m: float, yaw_deg: float, swap: bool, *,
                   sub: int = DP_SUBSTEPS, geos_only: bool = False) -> np.ndarray:
    """A strip cover with the strip boundaries chosen too: boundaries on a grid of
    pitch/``sub`` from the area's lowest point, each strip at most one pitch high (its
    rectangles, one footprint high, cover it), the partition minimising the sum of the
    strips' greedy counts by dynamic programming (optimal over such partitions, so never
    worse than a fixed-pitch strip cover whose offset is on the grid). The strips' counts
    come from :func:`_strip_counts_fast` (the same numbers as GEOS's) unless ``geos_only``; the
    chosen strips' segments from GEOS."""
    w, h = camera.stitch_footprint_size_m(alt_m)
    pu, pv = w * (1.0 - 3 * PLAN_SHRINK), h * (1.0 - 3 * PLAN_SHRINK)
    along, pitch = (pv, pu) if swap else (pu, pv)
    r, edges = _bracket_edges(region, yaw_deg, swap)
    _, ymin, _, ymax = r.bounds
    dy = pitch / sub
    n = max(1, int(math.ceil((ymax - ymin) / dy - 1e-9)))
    ys = ymin + dy * np.arange(n + 1)
    ii, kk = np.meshgrid(np.arange(n), np.arange(1, sub + 1), indexing="ij")
    jj = np.minimum(ii + kk, n)
    pair = np.unique(np.column_stack([ii.ravel(), jj.ravel()]), axis=0)
    lo, hi = ys[pair[:, 0]], ys[pair[:, 1]]
    if geos_only:
        counts, starts = _strip_counts(r, along, lo, hi)
    else:
        counts, starts = _strip_counts_fast(r, edges, along, lo, hi), None
    # strip (i, j) is pair row which[i, j - i]; every j − i ≤ sub with j ≤ n is a pair
    which = np.full((n, sub + 1), -1, np.intp)
    which[pair[:, 0], pair[:, 1] - pair[:, 0]] = np.arange(len(pair))
    cnt = np.asarray(counts, np.int64)
    best = np.full(n + 1, np.iinfo(np.int64).max, np.int64)
    prev = np.full(n + 1, -1, np.intp)
    best[0] = 0
    for j in range(1, n + 1):
        i = np.arange(max(0, j - sub), j)
        c = best[i] + cnt[which[i, j - i]]
        m = int(np.argmin(c))           # the first of the fewest, as a scan from the left
        best[j], prev[j] = c[m], i[m]
    path = []
    j = n
    while j > 0:
        i = int(prev[j])
        path.append((i, j, int(which[i, j - i])))
        j = i
    if starts is None:      # the chosen strips' segments, from GEOS
        ks = np.array([k for _, _, k in path], np.intp)
        c_geos, st_geos = _strip_counts(r, along, lo[ks], hi[ks])
        if not np.array_equal(c_geos, counts[ks]):     # never seen: the bracket's premise
            return dp_strip_cover(region, camera, alt_m, yaw_deg, swap, sub=sub, geos_only=True)
        starts = dict(zip(ks.tolist(), st_geos))
    cu, cv = [], []
    for i, j, k in path:
        for st in starts[k]:
            cu.append(st + along / 2)
            cv.append(0.5 * (ys[i] + ys[j]))
    return _strip_frame_to_local(cu, cv, swap, yaw_deg)


def search_strips(region, camera: Camera, alt_m: float, yaws_deg, *, seed: int = 0,
                  offsets: int = STRIP_OFFSETS, geos_only: bool = False,
                  swaps: tuple = (False, True)) -> tuple[np.ndarray, float, list, list]:
    """(points, yaw, [(yaw, count), ...], ranked): the fewest-rectangle strip cover over the
    yaws, both strip directions and the strip offsets (aligned with the area's extent,
    centred, and ``offsets`` random); ``ranked``: the best :data:`FINISH_CANDIDATES`
    covers found, (points, yaw), fewest first (ties: the first found). ``swaps``: the strip
    directions, False across the yaw (strips one footprint high), True along it.

    The fixed-pitch covers are counted by :func:`_offset_counts` (the counts GEOS would give,
    see :func:`_strip_counts_fast`) and only the ranked ones built (:func:`strip_cover`);
    ``geos_only`` builds every one with GEOS (the reference; also the fallback should a built
    cover's count disagree)."""
    rng = np.random.default_rng(seed)
    w, h = camera.stitch_footprint_size_m(alt_m)
    tried = []
    found = []          # (count, yaw, swap, offset, points or None)
    for yaw in yaws_deg:
        for swap in swaps:
            pitch = (w if swap else h) * (1.0 - 3 * PLAN_SHRINK)
            along = (h if swap else w) * (1.0 - 3 * PLAN_SHRINK)
            r, edges = _bracket_edges(region, yaw, swap)
            _, ymin, _, ymax = r.bounds
            span = ymax - ymin
            cand = [ymin + pitch / 2,
                    ymin + pitch / 2 - (math.ceil(span / pitch) * pitch - span) / 2]
            cand += list(ymin + rng.uniform(0.0, pitch, offsets))
            if geos_only:
                built = [strip_cover(region, camera, alt_m, yaw, off, swap) for off in cand]
                counts = [len(p) for p in built]
            else:
                built, counts = [None] * len(cand), _offset_counts(r, edges, along, pitch, cand)
            for off, cnt, pts in zip(cand, counts, built):
                tried.append((float(yaw), cnt))
                found.append((cnt, float(yaw), swap, off, pts))
                if len(found) > 256:      # keep the memory bounded on large areas
                    found.sort(key=lambda f: f[0])
                    del found[64:]
    found.sort(key=lambda f: f[0])
    configs = []
    for _, yaw, swap, _, _ in found:
        if (yaw, swap) not in configs:
            configs.append((yaw, swap))
        if len(configs) >= DP_CONFIGS:
            break
    for yaw, swap in configs:
        pts = dp_strip_cover(region, camera, alt_m, yaw, swap, geos_only=geos_only)
        tried.append((yaw, len(pts)))
        found.append((len(pts), yaw, swap, None, pts))
    found.sort(key=lambda f: f[0])
    ranked = []
    for cnt, yaw, swap, off, pts in found[:FINISH_CANDIDATES]:
        if pts is None:
            pts = strip_cover(region, camera, alt_m, yaw, off, swap)
            if len(pts) != cnt:         # never seen: the bracket's premise failed
                return search_strips(region, camera, alt_m, yaws_deg, seed=seed,
                                     offsets=offsets, geos_only=True, swaps=swaps)
        ranked.append((pts, yaw))
    return ranked[0][0], ranked[0][1], tried, ranked


def lattice_points(region, spacing_across_m: float, spacing_along_m: float, yaw_deg: float,
                   u0: float, v0: float) -> np.ndarray:
    """Points of the rectangular lattice (axes: across and along the yaw) with offset
    (u0, v0) in the rotated frame, covering the region's bounding box with one row spare."""
    uu, vv, right, fwd = _lattice_uv(region, spacing_across_m, spacing_along_m, yaw_deg, u0,
                                     v0)
    return np.outer(uu, right) + np.outer(vv, fwd)


def _lattice_uv(region, spacing_across_m, spacing_along_m, yaw_deg, u0, v0):
    """:func:`lattice_points` in the rotated frame: (u, v, right, fwd), rows of equal v
    consecutive."""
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
    return uu, vv, right, fwd


def _meeting(region, pts, alt, yaw, camera, *, uv=None, edges=None) -> np.ndarray:
    """The points whose planning rectangle meets the region in a positive area (GEOS's
    intersection area > 0). With ``uv`` (the points in the rotated frame, rows of equal v
    consecutive) and ``edges`` (:func:`_bracket_edges` at the yaw), the kernel
    decides first: a rectangle whose copy shrunk by a hair meets the region does (the copy
    lies in the rectangle's interior) the eroded region does; one whose grown copy misses the
    region does not; GEOS decides the rest."""
    n = len(pts)
    corners = rectangle_corners_m(pts, np.full(n, alt), np.full(n, yaw), camera, PLAN_SHRINK)
    if uv is None:
        todo = np.arange(n)
        keep = np.zeros(n, bool)
    else:
        from ._rect_kernels import meet_bracket
        w1, h1 = camera.stitch_footprint_size_m(1.0)
        a = alt * w1 / 2.0 * (1.0 - PLAN_SHRINK)
        b = alt * h1 / 2.0 * (1.0 - PLAN_SHRINK)
        thick, thin, eps = edges
        got = meet_bracket(*thin, *thick, np.ascontiguousarray(uv[0], float),
                           np.ascontiguousarray(uv[1], float), float(a), float(b), eps)
        keep = got == 1
        todo = np.flatnonzero(got < 0)
    if len(todo):
        rects = shapely.polygons(corners[todo])
        hit = todo[shapely.intersects(rects, region)]
        if len(hit):   # touching along an edge only: no share of the area
            share = shapely.area(shapely.intersection(shapely.polygons(corners[hit]), region))
            keep[hit[share > 0.0]] = True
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
                   seed: int = 0, geos_only: bool = False) -> tuple[np.ndarray, float, list]:
    """(points, yaw, [(yaw, count), ...]): the fewest lattice rectangles meeting the area
    (:func:`_meeting`; ``geos_only``: GEOS decides every rectangle)."""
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
        edges = _bracket_edges(region, yaw, False)[1]
        for u0, v0 in offsets:
            uu, vv, right, fwd = _lattice_uv(region, su, sv, yaw, u0, v0)
            pts = _meeting(region, np.outer(uu, right) + np.outer(vv, fwd), alt_m, yaw,
                           camera, uv=None if geos_only else (uu, vv), edges=edges)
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
    if allowed.covers(q):
        return np.array([q.x, q.y])
    # the nearest point lies on the allowed set's boundary, which GEOS's covers may round
    # either way: a step of at most 1 mm into ``ok`` keeps the share and is allowed (moving
    # it by _inside instead, off the feasible set, cost Katoomba 3 repair photos)
    inner = ok.representative_point()
    d = np.array([inner.x - q.x, inner.y - q.y])
    n = float(np.hypot(*d))
    for step in (1e-6, 1e-5, 1e-4, 1e-3):
        if n <= 0.0:
            break
        c = np.array([q.x, q.y]) + d / n * min(step, n)
        pt = shapely.Point(*c)
        if allowed.covers(pt) and feasible.covers(pt):
            return c
    return None


def _prune(region, pts, alt, yaw, camera, *, geos_only: bool = False) -> np.ndarray:
    """Drops every rectangle whose share of the region the others (still kept) see, smallest
    share first; GEOS decides, after the kernel's witness has kept those it can (all by GEOS
    if ``geos_only``)."""
    rects = rectangles(pts, np.full(len(pts), alt), np.full(len(pts), yaw), camera, PLAN_SHRINK)
    shares = shapely.intersection(rects, region)
    order = np.argsort(shapely.area(shares), kind="stable")
    alive = np.ones(len(pts), bool)
    tree = shapely.STRtree(rects)
    # the kernel's witness (a piece of the share no neighbour covers) keeps a rectangle
    # without GEOS; GEOS decides the others
    from ._rect_kernels import uncovered_witness
    _, (_, thin, eps) = _bracket_edges(region, yaw, False)
    psi = math.radians(yaw)
    cu = np.ascontiguousarray(pts @ np.array([math.cos(psi), -math.sin(psi)]), float)
    cv = np.ascontiguousarray(pts @ np.array([math.sin(psi), math.cos(psi)]), float)
    w1, h1 = camera.stitch_footprint_size_m(1.0)
    a = float(alt * w1 / 2.0 * (1.0 - PLAN_SHRINK))
    b = float(alt * h1 / 2.0 * (1.0 - PLAN_SHRINK))
    for k in order:
        near = [j for j in tree.query(rects[k]) if j != k and alive[j]]
        if not near:
            continue
        if not geos_only and uncovered_witness(*thin, cu, cv, a, b, int(k),
                                           np.array(near, np.int64), eps):
            continue
        if shares[k].difference(unary_union(rects[near])).area <= 0.0:
            alive[k] = False
    return pts[alive]


def _finish(region, allowed, pts, alt, yaw, camera, max_repairs):
    """Constraint 5.2 moves, repair and prune of one starting set: (covered, points, moved,
    moved keeping their share, repair points added)."""
    moved = kept_share = 0
    on = shapely.covers(allowed, shapely.points(pts)) if len(pts) else np.zeros(0, bool)
    for k in np.flatnonzero(~on):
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
    kept = _prune(region, pts, alt, yaw, camera)
    # nothing pruned: the same rectangles as ``rest``'s, no second union needed
    covered = (rest if len(kept) == len(pts) else
               _uncovered(region, kept, alt, yaw, camera)).area <= 0.0
    return covered, kept, moved, kept_share, added


def _any_pair_within(pts: np.ndarray, dist_m: float) -> bool:
    """Whether two of the points (k, 2) are at most ``dist_m`` apart: squared distance
    dx² + dy² ≤ dist_m², the test of scipy's ``cKDTree.query_pairs`` (numpy here: importing
    scipy.spatial costs more than this check). Points sorted by x; lag by lag, only the pairs
    whose dx² alone is within the bound stay (dx² grows with the lag)."""
    n = len(pts)
    if n < 2:
        return False
    r2 = dist_m * dist_m
    order = np.argsort(pts[:, 0], kind="stable")
    x, y = pts[order, 0], pts[order, 1]
    i = np.arange(n)
    lag = 1
    while len(i):
        i = i[i + lag < n]
        j = i + lag
        dx = x[i] - x[j]
        near = dx * dx <= r2
        i, j, dx = i[near], j[near], dx[near]
        dy = y[i] - y[j]
        if np.any(dx * dx + dy * dy <= r2):
            return True
        lag += 1
    return False


def rect_lattice_vantage_set(terrain: Terrain, camera: Camera, limits: Limits, *,
                             yaw_deg: float | None = None, seed: int = 0,
                             max_repairs: int = 200, lanes_along_yaw: bool = False
                             ) -> VantageSet:
    """Rectangle-footprint vantage set at ``limits.altitude_m`` (else ``max_alt_m``) on flat
    open ground, see the module docstring. ``yaw_deg`` fixes the yaw; else it is searched.
    ``lanes_along_yaw`` (a fixed wing, whose camera faces its heading): strip covers only
    in strips along the yaw, so that each strip is one straight pass."""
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
    sweep = yaws if yaw_deg is not None else sorted(
        set(yaws) | {float(a) for a in np.arange(0.0, 180.0, YAW_STEP_DEG)})
    s_pts, s_yaw, s_tried, ranked = search_strips(
        region, camera, alt, sweep, seed=seed,
        swaps=(True,) if lanes_along_yaw else (False, True))
    strip_count = len(s_pts)
    starts = [(pts, yaw, "lattice")] + [(p_, y_, "strips") for p_, y_ in ranked]
    starts.sort(key=lambda c: len(c[0]))
    best = None
    for pts_k, yaw_k, kind in starts[:FINISH_CANDIDATES]:
        got = _finish(region, allowed, pts_k.copy(), alt, yaw_k, camera, max_repairs)
        if best is None or (got[0], -len(got[1])) > (best[0], -len(best[1])):
            best = (*got, yaw_k, kind)
    covered, pts, moved, kept_share, added, yaw, start = best
    off = (np.flatnonzero(~shapely.covers(allowed, shapely.points(pts))).tolist() if len(pts)
           else [])
    if off:
        # constraint 5.2 whatever the start: a point left off the allowed set is put on it
        # and the cover repaired around it (seen once in a hypothesis run, not reproduced)
        for k in off:
            pts[k] = _inside(pts[k], allowed)
        covered, pts, _, _, more = _finish(region, allowed, pts, alt, yaw, camera, max_repairs)
        moved += len(off)
        added += more
    sep_ok = not _any_pair_within(pts, limits.separation_m)
    status = (PlannerStatus.EXACT if covered and sep_ok else
              PlannerStatus.APPROXIMATE if covered else PlannerStatus.INFEASIBLE)
    n = len(pts)
    w, h = camera.stitch_footprint_size_m(alt)
    notes = dict(generator="rectangular lattice or strip cover + move inside + repair + prune",
                 yaw_deg=yaw, yaws_tried=sorted({y for y, _ in tried}),
                 lattice_count=lattice_count, strip_count=strip_count, start=start,
                 moved_inside=moved,
                 moved_keeping_share=kept_share, repair_added=added,
                 count=n, altitude_m=alt, footprint_m=list(camera.footprint_size_m(alt)),
                 planned_footprint_m=[w, h], separation_ok=bool(sep_ok),
                 seed=seed, time_s=time.perf_counter() - t0)
    return VantageSet(xy_m=pts + origin, alt_m=np.full(n, alt),
                      footprint_radius_m=np.full(n, camera.footprint_radius_m(alt)),
                      method=METHOD, status=status, notes=notes, yaw_deg=np.full(n, yaw))
