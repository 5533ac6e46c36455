"""Closed chains of cubic Bézier curves, G1-continuous (thesis eq. 5.11–5.13).

Waypoints w_0 … w_{n-1} (3-D, metres, local frame x east / y north / z up) each carry a
unit heading h_i (azimuth θ_i in the x-y plane from +x, elevation ψ_i above it) and two
tangent lengths: ``la_i`` leaving w_i and ``lb_i`` arriving at w_i. Curve i runs from w_i
to w_{i+1 mod n} with control points

    P0 = w_i,  P1 = w_i + la_i·h_i,  P2 = w_{i+1} − lb_{i+1}·h_{i+1},  P3 = w_{i+1}.

Both curves meeting at w_i have their tangent there along +h_i, so the chain is
G1-continuous at every joint by construction (positive lengths). Curve parameters t ∈ [0,1].
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


def headings_from_angles(theta_rad: np.ndarray, psi_rad: np.ndarray) -> np.ndarray:
    """Unit vectors (n, 3) from azimuth θ (from +x towards +y) and elevation ψ (rad)."""
    th = np.asarray(theta_rad, float)
    ps = np.asarray(psi_rad, float)
    c = np.cos(ps)
    return np.stack([c * np.cos(th), c * np.sin(th), np.sin(ps)], axis=-1)


def angles_from_headings(h: np.ndarray):
    """Inverse of :func:`headings_from_angles`: (θ, ψ) in radians."""
    h = np.asarray(h, float)
    h = h / np.linalg.norm(h, axis=-1, keepdims=True)
    return np.arctan2(h[..., 1], h[..., 0]), np.arcsin(np.clip(h[..., 2], -1.0, 1.0))


def control_points(waypoints_m: np.ndarray, headings: np.ndarray, la_m: np.ndarray,
                   lb_m: np.ndarray) -> np.ndarray:
    """Control points (n, 4, 3) of the closed chain; curve i goes w_i → w_{i+1 mod n}."""
    w = np.asarray(waypoints_m, float)
    h = np.asarray(headings, float)
    h = h / np.linalg.norm(h, axis=1, keepdims=True)
    la = np.asarray(la_m, float)[:, None]
    lb = np.asarray(lb_m, float)[:, None]
    w1 = np.roll(w, -1, axis=0)
    h1 = np.roll(h, -1, axis=0)
    lb1 = np.roll(lb, -1, axis=0)
    return np.stack([w, w + la * h, w1 - lb1 * h1, w1], axis=1)


def evaluate(ctrl: np.ndarray, t: np.ndarray):
    """Points, first and second derivatives w.r.t. t of every curve at parameters ``t``.

    ``ctrl`` (n, 4, 3); returns three arrays (n, len(t), 3).
    """
    c = np.asarray(ctrl, float)
    t = np.asarray(t, float)[None, :, None]
    p0, p1, p2, p3 = (c[:, j, None, :] for j in range(4))
    u = 1.0 - t
    pos = u**3 * p0 + 3 * u**2 * t * p1 + 3 * u * t**2 * p2 + t**3 * p3
    d1 = 3 * u**2 * (p1 - p0) + 6 * u * t * (p2 - p1) + 3 * t**2 * (p3 - p2)
    d2 = 6 * u * (p2 - 2 * p1 + p0) + 6 * t * (p3 - 2 * p2 + p1)
    return pos, d1, d2


def geometry(d1: np.ndarray, d2: np.ndarray):
    """Unit tangents and curvature vectors κN (1/m) from parametric derivatives."""
    sp2 = np.sum(d1 * d1, axis=-1, keepdims=True)
    sp = np.sqrt(sp2)
    tang = d1 / np.maximum(sp, 1e-15)
    # r_ss = (B'' − (B''·T)T) / |B'|²
    curv = (d2 - np.sum(d2 * tang, axis=-1, keepdims=True) * tang) / np.maximum(sp2, 1e-30)
    return tang, curv


def curvature(ctrl: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Curvature κ = |B'×B''|/|B'|³ (1/m), shape (n, len(t))."""
    _, d1, d2 = evaluate(ctrl, t)
    num = np.linalg.norm(np.cross(d1, d2), axis=-1)
    den = np.linalg.norm(d1, axis=-1) ** 3
    return num / np.maximum(den, 1e-30)


def parameter_grid(k: int) -> np.ndarray:
    """k+1 parameters in [0, 1], denser near the ends (t = (1 − cos πu)/2).

    The curvature of a chain through waypoints concentrates near the waypoints, where
    the tangents are short; a cosine grid resolves it with few samples.
    """
    u = np.linspace(0.0, 1.0, k + 1)
    return 0.5 * (1.0 - np.cos(np.pi * u))


def lengths_m(ctrl: np.ndarray, k: int = 64) -> np.ndarray:
    """Arc length of every curve (m), by Gauss–Legendre quadrature of |B'(t)| on k panels."""
    x, wts = np.polynomial.legendre.leggauss(8)
    edges = np.linspace(0.0, 1.0, k + 1)
    a, b = edges[:-1, None], edges[1:, None]
    t = ((b - a) / 2 * x[None, :] + (a + b) / 2).ravel()
    w = np.tile(wts, k) * np.repeat((b - a).ravel() / 2, len(x))
    _, d1, _ = evaluate(ctrl, t)
    return np.linalg.norm(d1, axis=-1) @ w


def sample_chain(ctrl: np.ndarray, samples_per_curve) -> dict:
    """Dense samples of the closed chain, from w_0 around back to w_0.

    ``samples_per_curve`` is an int or an (n,) array (intervals per curve). Returns a dict
    with ``pos`` (N, 3), ``tang`` (N, 3), ``curv`` (N, 3) (at a joint the larger of the two
    curvature vectors, conservative for the speed cap), ``curve`` (N,) curve index of each
    sample (the joint sample belongs to the curve it starts), ``t`` (N,) curve parameter
    and ``joint`` (n+1,) sample index of every waypoint (the last is w_0 again).
    """
    c = np.asarray(ctrl, float)
    n = len(c)
    ks = np.broadcast_to(np.asarray(samples_per_curve, int), (n,))
    pos, tang, curv, cid, tt, joint = [], [], [], [], [], [0]
    prev_end_curv = None
    for i in range(n):
        t = parameter_grid(int(ks[i]))
        p, d1, d2 = evaluate(c[i:i + 1], t)
        tg, cv = geometry(d1[0], d2[0])
        p = p[0]
        if prev_end_curv is not None:
            # joint sample: keep the larger curvature of the two curves meeting there
            if np.linalg.norm(prev_end_curv) > np.linalg.norm(cv[0]):
                cv = cv.copy()
                cv[0] = prev_end_curv
        prev_end_curv = cv[-1]
        pos.append(p[:-1])
        tang.append(tg[:-1])
        curv.append(cv[:-1])
        cid.append(np.full(len(t) - 1, i))
        tt.append(t[:-1])
        joint.append(joint[-1] + len(t) - 1)
    # close the chain with w_0 (its curvature: larger of last curve end and first start)
    last_c = prev_end_curv if np.linalg.norm(prev_end_curv) > np.linalg.norm(curv[0][0]) \
        else curv[0][0]
    curv[0] = curv[0].copy()
    curv[0][0] = last_c
    pos.append(c[-1:, 3])
    tang.append(tang[0][:1])
    curv.append(last_c[None])
    cid.append(np.array([n - 1]))
    tt.append(np.array([1.0]))
    return {"pos": np.vstack(pos), "tang": np.vstack(tang), "curv": np.vstack(curv),
            "curve": np.concatenate(cid), "t": np.concatenate(tt), "joint": np.array(joint)}


# ---------------------------------------------------------------------------------------
# numba kernels used by the planner's inner loops (same formulas as above)

@njit(cache=True)
def sample_curve_nb(p0, p1, p2, p3, tgrid, pos, tang, curv, off):
    """Write samples of one curve at ``tgrid`` into rows off… of pos/tang/curv."""
    for j in range(tgrid.shape[0]):
        sample_at(p0[0], p0[1], p0[2], p1[0], p1[1], p1[2], p2[0], p2[1], p2[2],
                   p3[0], p3[1], p3[2], tgrid[j], pos, tang, curv, off + j)


@njit(cache=True, inline="always")
def _sample_one(p0, p1, p2, p3, t, u):
    """Position, first and second derivative of one coordinate at t (u = 1 − t)."""
    b0 = u * u * u
    b1 = 3.0 * u * u * t
    b2 = 3.0 * u * t * t
    b3 = t * t * t
    x = b0 * p0 + b1 * p1 + b2 * p2 + b3 * p3
    d1 = 3.0 * u * u * (p1 - p0) + 6.0 * u * t * (p2 - p1) + 3.0 * t * t * (p3 - p2)
    d2 = 6.0 * u * (p2 - 2.0 * p1 + p0) + 6.0 * t * (p3 - 2.0 * p2 + p1)
    return x, d1, d2


@njit(cache=True, inline="always")
def sample_at(p0x, p0y, p0z, p1x, p1y, p1z, p2x, p2y, p2z, p3x, p3y, p3z, t, pos, tang,
               curv, row):
    """Row ``row`` of pos/tang/curv: the curve's point, unit tangent and curvature vector
    at t, on scalars (no per-sample arrays: the planner's inner loop calls this millions of
    times)."""
    u = 1.0 - t
    x, d1x, d2x = _sample_one(p0x, p1x, p2x, p3x, t, u)
    y, d1y, d2y = _sample_one(p0y, p1y, p2y, p3y, t, u)
    z, d1z, d2z = _sample_one(p0z, p1z, p2z, p3z, t, u)
    pos[row, 0] = x
    pos[row, 1] = y
    pos[row, 2] = z
    sp2 = 0.0
    sp2 += d1x * d1x
    sp2 += d1y * d1y
    sp2 += d1z * d1z
    sp = math.sqrt(sp2)
    if sp < 1e-15:
        sp = 1e-15
        sp2 = 1e-30
    tx = d1x / sp
    ty = d1y / sp
    tz = d1z / sp
    tang[row, 0] = tx
    tang[row, 1] = ty
    tang[row, 2] = tz
    dot = 0.0
    dot += d2x * tx
    dot += d2y * ty
    dot += d2z * tz
    curv[row, 0] = (d2x - dot * tx) / sp2
    curv[row, 1] = (d2y - dot * ty) / sp2
    curv[row, 2] = (d2z - dot * tz) / sp2
