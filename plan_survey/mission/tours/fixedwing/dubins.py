"""Dubins shortest paths between poses, scalar and vectorised (numpy), and their sampling.

A pose is ``(x_m, y_m, heading_rad)`` in the local frame (x east, y north, metres; heading
measured anticlockwise from +x). The vehicle moves forward at unit speed with curvature at most
1/ρ. The shortest path is one of six words (Dubins 1957): LSL, LSR, RSL, RSR, RLR, LRL, where
L/R are arcs of radius ρ turning left (anticlockwise) / right and S is a straight segment.

The closed forms follow Shkel & Lumelsky (2001) in the normalised frame (start at the origin,
the goal on the +x axis at distance d/ρ, α and β the start/goal headings relative to that
axis), as in A. Walker's widely used ``dubins`` C library. Hand-written here because the PyPI
``dubins`` package ships no wheels for current Pythons; the forms are checked in
``tests/test_dubins.py`` against closed cases and by integrating every word forward.

Segment lengths returned are in metres (already multiplied by ρ).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

TWO_PI = 2.0 * math.pi

#: Word names, in the index order used by the vectorised functions.
WORDS = ("LSL", "LSR", "RSL", "RSR", "RLR", "LRL")

# Turn direction of each segment of each word: +1 left, -1 right, 0 straight.
_SEG_TURN = np.array(
    [[1, 0, 1], [1, 0, -1], [-1, 0, 1], [-1, 0, -1], [-1, 1, -1], [1, -1, 1]], dtype=float
)


@dataclass(frozen=True)
class DubinsPath:
    """A Dubins path: start pose ``q0`` (x_m, y_m, heading_rad), ``word``, ``segments_m``
    (three lengths in metres) and radius ``rho_m``. ``length_m`` is their sum."""

    q0: tuple
    word: str
    segments_m: tuple
    rho_m: float

    @property
    def length_m(self) -> float:
        return float(sum(self.segments_m))

    def end_pose(self) -> tuple:
        """The pose reached at the end of the path (forward integration of the segments)."""
        x, y, h = self.q0
        for turn, seg in zip(_SEG_TURN[WORDS.index(self.word)], self.segments_m):
            x, y, h = _advance(x, y, h, turn, seg, self.rho_m)
        return (x, y, h)

    def sample(self, step_m: float, *, include_end: bool = True) -> np.ndarray:
        """Positions and headings every ``step_m`` along the path (and at every segment
        junction), as an (k, 3) array x_m, y_m, heading_rad; starts exactly at ``q0`` and
        (with ``include_end``) ends at the end pose."""
        return sample_path(self.q0, WORDS.index(self.word), self.segments_m, self.rho_m,
                           step_m, include_end=include_end)


def _mod2pi(a):
    # an angle a hair below 2π is a rounding artefact of an angle ≈ 0 (a full extra loop is
    # never part of a shortest path); snapping moves the end point by < 1e-9·ρ
    m = np.mod(a, TWO_PI)
    return np.where(m > TWO_PI - 1e-9, 0.0, m)


def _advance(x, y, h, turn, s, rho):
    """Pose after arc length ``s`` from (x, y, h) turning ``turn`` (+1 L, -1 R, 0 S)."""
    if turn == 0:
        return x + s * math.cos(h), y + s * math.sin(h), h
    dh = turn * s / rho
    h1 = h + dh
    # centre of the turning circle is at ρ to the left (turn +1) or right (−1) of the heading
    x1 = x + turn * rho * (math.sin(h1) - math.sin(h))
    y1 = y - turn * rho * (math.cos(h1) - math.cos(h))
    return x1, y1, h1


def _words_normalised(d, a, b):
    """t, p, q (normalised, in units of ρ) for all six words; invalid words are inf.

    ``d`` normalised distance, ``a``/``b`` start/goal headings relative to the chord, all
    numpy arrays of the same shape. Returns an array (6, 3, ...) of segment lengths.
    """
    sa, sb, ca, cb = np.sin(a), np.sin(b), np.cos(a), np.cos(b)
    cab = np.cos(a - b)
    d2 = d * d
    out = np.full((6, 3) + np.shape(d), np.inf)
    with np.errstate(invalid="ignore", divide="ignore"):
        # LSL
        p2 = 2.0 + d2 - 2.0 * cab + 2.0 * d * (sa - sb)
        ok = p2 >= -1e-12
        # p = |(d + sa − sb, cb − ca)|; at p ≈ 0 (both circles coincide) the tangent
        # direction is undefined and the path is the single arc b − a
        tmp = np.arctan2(cb - ca, d + sa - sb)
        one = p2 < 1e-14
        out[0, 0] = np.where(ok, np.where(one, _mod2pi(b - a), _mod2pi(-a + tmp)), np.inf)
        out[0, 1] = np.where(ok, np.sqrt(np.maximum(p2, 0)), np.inf)
        out[0, 2] = np.where(ok, np.where(one, 0.0, _mod2pi(b - tmp)), np.inf)
        # LSR
        p2 = -2.0 + d2 + 2.0 * cab + 2.0 * d * (sa + sb)
        ok = p2 >= -1e-12
        p = np.sqrt(np.maximum(p2, 0))
        tmp = np.arctan2(-ca - cb, d + sa + sb) - np.arctan2(-2.0, p)
        out[1, 0] = np.where(ok, _mod2pi(-a + tmp), np.inf)
        out[1, 1] = np.where(ok, p, np.inf)
        out[1, 2] = np.where(ok, _mod2pi(-b + tmp), np.inf)
        # RSL
        p2 = -2.0 + d2 + 2.0 * cab - 2.0 * d * (sa + sb)
        ok = p2 >= -1e-12
        p = np.sqrt(np.maximum(p2, 0))
        tmp = np.arctan2(ca + cb, d - sa - sb) - np.arctan2(2.0, p)
        out[2, 0] = np.where(ok, _mod2pi(a - tmp), np.inf)
        out[2, 1] = np.where(ok, p, np.inf)
        out[2, 2] = np.where(ok, _mod2pi(b - tmp), np.inf)
        # RSR
        p2 = 2.0 + d2 - 2.0 * cab + 2.0 * d * (sb - sa)
        ok = p2 >= -1e-12
        tmp = np.arctan2(ca - cb, d - sa + sb)
        one = p2 < 1e-14
        out[3, 0] = np.where(ok, np.where(one, _mod2pi(a - b), _mod2pi(a - tmp)), np.inf)
        out[3, 1] = np.where(ok, np.sqrt(np.maximum(p2, 0)), np.inf)
        out[3, 2] = np.where(ok, np.where(one, 0.0, _mod2pi(-b + tmp)), np.inf)
        # RLR
        c = (6.0 - d2 + 2.0 * cab + 2.0 * d * (sa - sb)) / 8.0
        ok = np.abs(c) <= 1.0
        phi = np.arctan2(ca - cb, d - sa + sb)
        p = _mod2pi(TWO_PI - np.arccos(np.clip(c, -1.0, 1.0)))
        t = _mod2pi(a - phi + p / 2.0)
        out[4, 0] = np.where(ok, t, np.inf)
        out[4, 1] = np.where(ok, p, np.inf)
        out[4, 2] = np.where(ok, _mod2pi(a - b - t + p), np.inf)
        # LRL
        c = (6.0 - d2 + 2.0 * cab + 2.0 * d * (sb - sa)) / 8.0
        ok = np.abs(c) <= 1.0
        phi = np.arctan2(ca - cb, d + sa - sb)
        p = _mod2pi(TWO_PI - np.arccos(np.clip(c, -1.0, 1.0)))
        t = _mod2pi(-a - phi + p / 2.0)
        out[5, 0] = np.where(ok, t, np.inf)
        out[5, 1] = np.where(ok, p, np.inf)
        out[5, 2] = np.where(ok, _mod2pi(b - a - t + p), np.inf)
    return out


def _normalise(q0, q1, rho):
    q0 = np.asarray(q0, dtype=float)
    q1 = np.asarray(q1, dtype=float)
    dx = q1[..., 0] - q0[..., 0]
    dy = q1[..., 1] - q0[..., 1]
    d = np.hypot(dx, dy) / rho
    theta = np.where(d > 0, np.arctan2(dy, dx), 0.0)
    a = _mod2pi(q0[..., 2] - theta)
    b = _mod2pi(q1[..., 2] - theta)
    return d, a, b


def all_words(q0, q1, rho_m: float) -> np.ndarray:
    """Segment lengths in metres of all six words, shape (6, 3, ...) (inf where a word does
    not exist). ``q0``/``q1`` are poses of shape (3,) or (..., 3)."""
    d, a, b = _normalise(q0, q1, rho_m)
    return _words_normalised(d, a, b) * rho_m


def shortest_many(q0, q1, rho_m: float):
    """Vectorised shortest Dubins paths for pose arrays ``q0``, ``q1`` of shape (..., 3).

    Returns ``(length_m, word_index, segments_m)`` with shapes (...), (...), (..., 3).
    """
    segs = all_words(q0, q1, rho_m)                       # (6, 3, ...)
    tot = segs.sum(axis=1)                                 # (6, ...)
    w = np.argmin(tot, axis=0)
    length = np.take_along_axis(tot, w[None], axis=0)[0]
    seg = np.take_along_axis(segs, w[None, None], axis=0)[0]   # (3, ...)
    return length, w, np.moveaxis(seg, 0, -1)


def lengths(q0, q1, rho_m: float) -> np.ndarray:
    """Vectorised shortest Dubins path lengths (metres) for pose arrays of shape (..., 3);
    broadcasting applies, so (n, 1, 3) against (1, m, 3) gives the (n, m) matrix."""
    d, a, b = _normalise(q0, q1, rho_m)
    return _words_normalised(d, a, b).sum(axis=1).min(axis=0) * rho_m


def shortest_path(q0, q1, rho_m: float) -> DubinsPath:
    """The shortest Dubins path from pose ``q0`` to pose ``q1`` with turn radius ``rho_m``."""
    if not rho_m > 0:
        raise ValueError(f"turn radius must be positive, got {rho_m}")
    length, w, seg = shortest_many(np.asarray(q0, float), np.asarray(q1, float), rho_m)
    return DubinsPath(tuple(float(v) for v in q0), WORDS[int(w)],
                      tuple(float(s) for s in seg), float(rho_m))


def path_length(q0, q1, rho_m: float) -> float:
    """Length in metres of the shortest Dubins path from ``q0`` to ``q1``."""
    return float(lengths(np.asarray(q0, float), np.asarray(q1, float), rho_m))


def sample_path(q0, word_index: int, segments_m, rho_m: float, step_m: float, *,
                include_end: bool = True) -> np.ndarray:
    """Sample a Dubins path given by its start pose, word index and segment lengths.

    Returns (k, 3) x_m, y_m, heading_rad (heading not wrapped) with spacing ≤ ``step_m``,
    including the start, every segment junction and (if ``include_end``) the end.
    """
    if not step_m > 0:
        raise ValueError(f"sampling step must be positive, got {step_m}")
    x, y, h = (float(v) for v in q0)
    out = [np.array([[x, y, h]])]
    for turn, seg in zip(_SEG_TURN[word_index], segments_m):
        seg = float(seg)
        if seg <= 0.0:
            continue
        k = max(1, int(math.ceil(seg / step_m - 1e-9)))
        s = np.linspace(0.0, seg, k + 1)[1:]
        if turn == 0:
            pts = np.column_stack([x + s * math.cos(h), y + s * math.sin(h), np.full_like(s, h)])
        else:
            hh = h + turn * s / rho_m
            pts = np.column_stack([x + turn * rho_m * (np.sin(hh) - math.sin(h)),
                                   y - turn * rho_m * (np.cos(hh) - math.cos(h)), hh])
        out.append(pts)
        x, y, h = _advance(x, y, h, turn, seg, rho_m)
        out[-1][-1] = (x, y, h)      # the junction exactly as the next segment starts
    res = np.vstack(out)
    if not include_end and len(res) > 1:
        res = res[:-1]
    return res


def segment_turns(word_index: int) -> np.ndarray:
    """Turn direction of the three segments of a word: +1 left, −1 right, 0 straight."""
    return _SEG_TURN[word_index].copy()


def fast_lengths(q0, q1, rho_m: float) -> np.ndarray:
    """Same as :func:`lengths` (broadcasting pose arrays (..., 3)), computed by the compiled
    kernel in ``_dubins_kernels``: for the planners' many small calls."""
    from ._dubins_kernels import lengths_flat

    a, b = np.broadcast_arrays(np.asarray(q0, float), np.asarray(q1, float))
    shape = a.shape[:-1]
    out = lengths_flat(np.ascontiguousarray(a.reshape(-1, 3)),
                       np.ascontiguousarray(b.reshape(-1, 3)), float(rho_m))
    return out.reshape(shape)


#: largest turn between two consecutive waypoints on an arc (rad)
ARC_WAYPOINT_STEP_RAD = math.radians(30.0)


def path_waypoints(q0, q1, rho_m: float, *, arc_step_rad: float = ARC_WAYPOINT_STEP_RAD):
    """Shaping waypoints (x, y) along the shortest Dubins path q0 → q1, excluding q1 itself:
    at every junction between segments and along every arc every ≤ ``arc_step_rad`` of turn.
    Returns (points (k, 2), arc length from q0 of each (k,))."""
    p = shortest_path(q0, q1, rho_m)
    turns = segment_turns(WORDS.index(p.word))
    x, y, h = (float(v) for v in q0)
    pts, s_at = [], []
    s0 = 0.0
    total = p.length_m
    for turn, seg in zip(turns, p.segments_m):
        if seg <= 1e-9:
            continue
        sub = 1 if turn == 0 else max(1, int(math.ceil(seg / rho_m / arc_step_rad - 1e-9)))
        for j in range(1, sub + 1):
            s = seg * j / sub
            xx, yy, _ = _advance(x, y, h, turn, s, rho_m)
            if s0 + s < total - 1e-6 * max(1.0, rho_m):
                pts.append((xx, yy))
                s_at.append(s0 + s)
        x, y, h = _advance(x, y, h, turn, seg, rho_m)
        s0 += seg
    return np.array(pts).reshape(-1, 2), np.array(s_at)
