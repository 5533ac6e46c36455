"""Velocity profile and travel time of a multirotor along a sampled 3-D curve (§5.3.2.2).

The vehicle is a point mass whose horizontal and vertical motions are limited separately
(the thesis's model, after Faigl & Váňa): horizontal speed ≤ ``v_hor``, horizontal
acceleration ≤ ``a_hor``, vertical speed ≤ ``v_ver``, vertical acceleration ≤ ``a_ver``.
Along a curve r(s) (arc length s, unit tangent T = r', curvature vector K = r'' = κN)
flown at speed v with tangential acceleration a_t, the acceleration is a_t·T + v²·K, so

* speed caps:  v·|T_h| ≤ v_hor,  v·|T_z| ≤ v_ver,  v²·|K_h| ≤ a_hor,  v²·|K_z| ≤ a_ver
  (on a horizontal curve this is the thesis's v ≤ min(v_hor, √(a_hor/κ)));
* tangential acceleration: the interval of a_t with |a_t·T_h + v²K_h| ≤ a_hor and
  |a_t·T_z + v²K_z| ≤ a_ver (on a horizontal curve a_t ≤ √(a_hor² − a_rad²), a_rad = v²κ).

A forward pass accelerates as hard as allowed, a backward pass brakes as hard as allowed,
the profile is their minimum, and the time is Σ 2·ds/(v_i + v_{i+1}) (exact for a constant
acceleration between samples). The curve is given by samples with (optionally) analytic
tangents and curvature vectors; without them both are estimated by finite differences.

Frames: positions in the local metric frame (x east, y north, z up), metres; speeds m/s.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np
from numba import njit

_INF = 1e300


def kinematic_limits(vehicle) -> Tuple[float, float, float, float]:
    """(v_hor, a_hor, v_ver, a_ver) of a Multirotor (m/s, m/s²)."""
    return (float(vehicle.v_hor_m_s), float(vehicle.a_hor_m_s2),
            float(vehicle.v_ver_m_s), float(vehicle.a_ver_m_s2))


@njit(cache=True)
def _accel_bounds(tx, ty, tz, kx, ky, kz, v, a_hor, a_ver):
    """Interval [lo, hi] of feasible tangential accelerations at speed v (lo ≤ 0 ≤ hi).

    Horizontal: |a·T_h + v²K_h|² ≤ a_hor² is a quadratic in a; vertical is linear.
    If the radial part alone already breaks a limit (v above the cap) returns (0, 0).
    """
    v2 = v * v
    cx = v2 * kx
    cy = v2 * ky
    cz = v2 * kz
    hi = _INF
    lo = -_INF
    qa = tx * tx + ty * ty
    qb = tx * cx + ty * cy
    qc = cx * cx + cy * cy - a_hor * a_hor
    if qc > 0.0:
        return 0.0, 0.0
    if qa > 1e-12:
        disc = qb * qb - qa * qc
        if disc < 0.0:
            disc = 0.0
        sq = math.sqrt(disc)
        h = (-qb + sq) / qa
        lw = (-qb - sq) / qa
        if h < hi:
            hi = h
        if lw > lo:
            lo = lw
    if abs(cz) > a_ver:
        return 0.0, 0.0
    if abs(tz) > 1e-12:
        b1 = (a_ver - cz) / tz
        b2 = (-a_ver - cz) / tz
        h = max(b1, b2)
        lw = min(b1, b2)
        if h < hi:
            hi = h
        if lw > lo:
            lo = lw
    if hi < 0.0:
        hi = 0.0
    if lo > 0.0:
        lo = 0.0
    return lo, hi


@njit(cache=True)
def speed_caps(tang, curv, v_hor, a_hor, v_ver, a_ver):
    """Largest speed at each sample allowed by the speed limits and the radial acceleration."""
    k = tang.shape[0]
    cap = np.empty(k)
    for i in range(k):
        th = math.sqrt(tang[i, 0] ** 2 + tang[i, 1] ** 2)
        tz = abs(tang[i, 2])
        kh = math.sqrt(curv[i, 0] ** 2 + curv[i, 1] ** 2)
        kz = abs(curv[i, 2])
        c = _INF
        if th > 1e-12:
            c = min(c, v_hor / th)
        if tz > 1e-12:
            c = min(c, v_ver / tz)
        if kh > 1e-12:
            c = min(c, math.sqrt(a_hor / kh))
        if kz > 1e-12:
            c = min(c, math.sqrt(a_ver / kz))
        # a tiny margin so that the quadratic stays solvable after rounding
        cap[i] = c * (1.0 - 1e-9)
    return cap


@njit(cache=True)
def profile_passes(ds, tang, curv, cap, v0, v1, a_hor, a_ver):
    """Forward–backward passes: speeds (k,) with v[0] ≤ v0, v[-1] ≤ v1, v ≤ cap."""
    k = cap.shape[0]
    v = np.empty(k)
    v[0] = min(v0, cap[0])
    for i in range(k - 1):
        lo, hi = _accel_bounds(tang[i, 0], tang[i, 1], tang[i, 2], curv[i, 0], curv[i, 1],
                               curv[i, 2], v[i], a_hor, a_ver)
        vn = math.sqrt(v[i] * v[i] + 2.0 * hi * ds[i])
        if vn > cap[i + 1]:
            vn = cap[i + 1]
        lo2, hi2 = _accel_bounds(tang[i + 1, 0], tang[i + 1, 1], tang[i + 1, 2],
                                 curv[i + 1, 0], curv[i + 1, 1], curv[i + 1, 2], vn,
                                 a_hor, a_ver)
        if hi2 < hi:
            vn = min(vn, math.sqrt(v[i] * v[i] + 2.0 * hi2 * ds[i]))
        v[i + 1] = vn
    if v[k - 1] > v1:
        v[k - 1] = v1
    for i in range(k - 1, 0, -1):
        lo, hi = _accel_bounds(tang[i, 0], tang[i, 1], tang[i, 2], curv[i, 0], curv[i, 1],
                               curv[i, 2], v[i], a_hor, a_ver)
        d = -lo
        vp = math.sqrt(v[i] * v[i] + 2.0 * d * ds[i - 1])
        if vp < v[i - 1]:
            lo2, hi2 = _accel_bounds(tang[i - 1, 0], tang[i - 1, 1], tang[i - 1, 2],
                                     curv[i - 1, 0], curv[i - 1, 1], curv[i - 1, 2], vp,
                                     a_hor, a_ver)
            if -lo2 < d:
                vp = math.sqrt(v[i] * v[i] + 2.0 * (-lo2) * ds[i - 1])
            v[i - 1] = vp
    return v


@njit(cache=True)
def segment_times(ds, v):
    """Time of each sample interval, 2·ds/(v_i + v_{i+1}) (s); inf if it cannot move."""
    n = ds.shape[0]
    dt = np.empty(n)
    for i in range(n):
        sv = v[i] + v[i + 1]
        if ds[i] <= 0.0:
            dt[i] = 0.0
        elif sv <= 0.0:
            dt[i] = _INF
        else:
            dt[i] = 2.0 * ds[i] / sv
    return dt


@njit(cache=True)
def profile_time_s(ds, tang, curv, v0, v1, v_hor, a_hor, v_ver, a_ver):
    """Travel time (s) along the samples from speed v0 to speed v1 (both capped)."""
    cap = speed_caps(tang, curv, v_hor, a_hor, v_ver, a_ver)
    v = profile_passes(ds, tang, curv, cap, v0, v1, a_hor, a_ver)
    return segment_times(ds, v).sum()


def finite_difference_geometry(path_m: np.ndarray, closed: bool = False):
    """Unit tangents and curvature vectors (1/m) of a polyline by arc-length differences.

    Central differences on a non-uniform grid; with ``closed`` the path wraps around
    (the last sample must not repeat the first).
    """
    p = np.asarray(path_m, float)
    if closed:
        ext = np.vstack([p[-2:], p, p[:2]])  # two each side: the tangent's gradient too
    else:
        ext = p
    seg = np.diff(ext, axis=0)
    ds = np.linalg.norm(seg, axis=1)
    s = np.concatenate([[0.0], np.cumsum(ds)])
    # np.gradient wants strictly increasing coordinates
    s = s + np.arange(len(s)) * 1e-12
    d1 = np.gradient(ext, s, axis=0, edge_order=1)
    n1 = np.linalg.norm(d1, axis=1, keepdims=True)
    tang = d1 / np.maximum(n1, 1e-15)
    curv = np.gradient(tang, s, axis=0, edge_order=1)
    # keep only the component normal to the tangent (r'' ⟂ r' for an arc-length curve)
    curv = curv - np.sum(curv * tang, axis=1, keepdims=True) * tang
    if closed:
        tang, curv = tang[2:-2], curv[2:-2]
    return tang, curv


@dataclass(frozen=True)
class SpeedProfile:
    """Speeds along samples of a curve.

    ``s_m`` cumulative arc length, ``speed_m_s`` the profile speed, ``t_s`` the time at
    each sample (from 0), ``time_s`` the total. For a periodic profile the last sample is
    the first one again, one period later.
    """

    s_m: np.ndarray
    speed_m_s: np.ndarray
    t_s: np.ndarray
    time_s: float


def speed_profile(path_m: np.ndarray, vehicle=None, *, limits4: Optional[tuple] = None,
                  tangents: Optional[np.ndarray] = None, curvature: Optional[np.ndarray] = None,
                  v_start_m_s: float = 0.0, v_end_m_s: float = 0.0,
                  periodic: bool = False) -> SpeedProfile:
    """Velocity profile along ``path_m`` (k, 3) for a multirotor.

    ``vehicle`` is a Multirotor (or give ``limits4`` = (v_hor, a_hor, v_ver, a_ver)).
    ``tangents`` (k, 3) unit vectors and ``curvature`` (k, 3) curvature vectors κN (1/m)
    may be given analytically; otherwise finite differences are used. Start and end speeds
    default to zero (rest to rest); ``math.inf`` leaves an end free. With ``periodic`` the
    path is a closed loop flown over and over without stopping (the last sample must equal
    the first): the steady-state profile is returned.
    """
    lim = kinematic_limits(vehicle) if limits4 is None else tuple(map(float, limits4))
    v_hor, a_hor, v_ver, a_ver = lim
    p = np.asarray(path_m, float)
    if len(p) < 2:
        return SpeedProfile(np.zeros(len(p)), np.zeros(len(p)), np.zeros(len(p)), 0.0)
    if tangents is None or curvature is None:
        if periodic:
            t_, c_ = finite_difference_geometry(p[:-1], closed=True)
            tangents = np.vstack([t_, t_[:1]])
            curvature = np.vstack([c_, c_[:1]])
        else:
            tangents, curvature = finite_difference_geometry(p)
    tang = np.ascontiguousarray(tangents, dtype=float)
    curv = np.ascontiguousarray(curvature, dtype=float)
    ds = np.linalg.norm(np.diff(p, axis=0), axis=1)
    if periodic:
        # unroll three laps, free ends, keep the middle lap: braking and acceleration
        # shorter than a lap have then wrapped around consistently
        k = len(p)
        t3 = np.vstack([tang[:-1]] * 3 + [tang[:1]])
        c3 = np.vstack([curv[:-1]] * 3 + [curv[:1]])
        d3 = np.concatenate([ds] * 3)
        cap = speed_caps(t3, c3, v_hor, a_hor, v_ver, a_ver)
        v3 = profile_passes(d3, t3, c3, cap, _INF, _INF, a_hor, a_ver)
        v = v3[k - 1:2 * k - 1]
    else:
        cap = speed_caps(tang, curv, v_hor, a_hor, v_ver, a_ver)
        v0 = _INF if math.isinf(v_start_m_s) else float(v_start_m_s)
        v1 = _INF if math.isinf(v_end_m_s) else float(v_end_m_s)
        v = profile_passes(ds, tang, curv, cap, v0, v1, a_hor, a_ver)
    dt = segment_times(ds, v)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    s = np.concatenate([[0.0], np.cumsum(ds)])
    return SpeedProfile(s_m=s, speed_m_s=v, t_s=t, time_s=float(t[-1]))


def rest_to_rest_time_s(length_m: float, v_max_m_s: float, a_max_m_s2: float) -> float:
    """Closed form: straight segment from rest to rest, bang–(coast)–bang (s).

    2√(L/a) if L ≤ v²/a (never reaches v), else L/v + v/a.
    """
    L, v, a = float(length_m), float(v_max_m_s), float(a_max_m_s2)
    if L <= 0.0:
        return 0.0
    if L <= v * v / a:
        return 2.0 * math.sqrt(L / a)
    return L / v + v / a


def _leg_limits(d, lim):
    v_hor, a_hor, v_ver, a_ver = lim
    L = float(np.linalg.norm(d))
    uh = math.hypot(d[0], d[1]) / L
    uz = abs(d[2]) / L
    v = min(v_hor / uh if uh > 1e-12 else _INF, v_ver / uz if uz > 1e-12 else _INF)
    a = min(a_hor / uh if uh > 1e-12 else _INF, a_ver / uz if uz > 1e-12 else _INF)
    return L, v, a


def straight_leg_clock_s(p_m, q_m, s_m: np.ndarray, vehicle=None, *,
                         limits4: Optional[tuple] = None) -> np.ndarray:
    """Times (s) at arc positions ``s_m`` along the rest-to-rest straight leg p→q."""
    lim = kinematic_limits(vehicle) if limits4 is None else tuple(map(float, limits4))
    d = np.asarray(q_m, float) - np.asarray(p_m, float)
    s = np.asarray(s_m, float)
    if float(np.linalg.norm(d)) <= 0.0:
        return np.zeros_like(s)
    L, v, a = _leg_limits(d, lim)
    s_acc = min(v * v / (2 * a), L / 2)
    v_pk = math.sqrt(2 * a * s_acc)
    T = rest_to_rest_time_s(L, v, a)
    t_acc = v_pk / a
    return np.where(s <= s_acc, np.sqrt(2 * np.maximum(s, 0) / a),
                    np.where(s <= L - s_acc, t_acc + (s - s_acc) / v_pk,
                             T - np.sqrt(2 * np.maximum(L - s, 0) / a)))


def straight_leg_time_s(p_m: np.ndarray, q_m: np.ndarray, vehicle=None, *,
                        limits4: Optional[tuple] = None) -> float:
    """Rest-to-rest time (s) of the straight 3-D leg p→q under separate h/v limits.

    Along a fixed direction the horizontal and vertical parts scale together, so the
    speed limit along the leg is min(v_hor/|u_h|, v_ver/|u_z|) and likewise for the
    acceleration (u the unit direction).
    """
    lim = kinematic_limits(vehicle) if limits4 is None else tuple(map(float, limits4))
    d = np.asarray(q_m, float) - np.asarray(p_m, float)
    if float(np.linalg.norm(d)) <= 0.0:
        return 0.0
    return rest_to_rest_time_s(*_leg_limits(d, lim))
