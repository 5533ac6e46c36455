"""numba kernels of the SOM-Bézier planner (see som.py for the algorithm and its sources).

Arrays are in tour order: index 0 is home (radius 0), W waypoints (n, 3), P targets (n, 3),
R neighbourhood radii (n,), H unit headings (n, 3), LA/LB tangent lengths (n,) in metres.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .._tsp_kernels import move_segment
from .bezier import sample_at
from .velocity import profile_passes, segment_times, speed_caps

_INF = 1e300


# --------------------------------------------------------------------------- SOM (Alg. 4)

@njit(cache=True)
def som_adapt(targets, radii, perms, n_neurons, mu, eta, gain0, home, r0):
    """Self-organising map for the (3-D) TSP with neighbourhoods, Algorithm 4.

    A ring of ``n_neurons`` neurons starts on a horizontal circle of radius ``r0`` around
    ``home``. Each epoch presents every target in the order ``perms[epoch]``; the winner is
    the nearest neuron not yet a winner in this epoch; it and its ring neighbours (ring
    distance d < 0.2M) move towards the alternate location s_p (where the segment
    winner→target enters the target's δ-sphere) by μ·exp(−d²/σ²). σ decays by (1 − η)
    per epoch. Stops when every winner lies in its target's neighbourhood, or when the
    epochs in ``perms`` run out. Returns (winner ring index per target, neuron positions,
    epochs used).
    """
    n = targets.shape[0]
    M = n_neurons
    nu = np.empty((M, 3))
    for j in range(M):
        a = 2.0 * math.pi * j / M
        nu[j, 0] = home[0] + r0 * math.cos(a)
        nu[j, 1] = home[1] + r0 * math.sin(a)
        nu[j, 2] = home[2]
    winner = np.full(n, -1, np.int64)
    used = np.zeros(M, np.bool_)
    sigma = gain0
    dmax = 0.2 * M
    epochs = perms.shape[0]
    e_used = 0
    for e in range(epochs):
        e_used = e + 1
        used[:] = False
        inside = True
        for q in range(n):
            p = perms[e, q]
            best = -1
            bd = _INF
            for j in range(M):
                if used[j]:
                    continue
                d2 = ((nu[j, 0] - targets[p, 0]) ** 2 + (nu[j, 1] - targets[p, 1]) ** 2
                      + (nu[j, 2] - targets[p, 2]) ** 2)
                if d2 < bd:
                    bd = d2
                    best = j
            used[best] = True
            winner[p] = best
            dist = math.sqrt(bd)
            sp = np.empty(3)
            if dist > radii[p]:
                f = radii[p] / dist
                for a in range(3):
                    sp[a] = targets[p, a] + f * (nu[best, a] - targets[p, a])
            else:
                for a in range(3):
                    sp[a] = nu[best, a]
            # adapt the winner and its neighbours (ring distance d < 0.2 M)
            dlim = int(math.ceil(dmax)) - 1
            if dlim < 0:
                dlim = 0
            if 2 * dlim + 1 > M:
                dlim = (M - 1) // 2
            for dd in range(-dlim, dlim + 1):
                d = abs(dd)
                if d >= dmax and d > 0:
                    continue
                j = (best + dd) % M
                g = mu * math.exp(-(d * d) / (sigma * sigma))
                for a in range(3):
                    nu[j, a] += g * (sp[a] - nu[j, a])
            # after adaptation, is the winner inside the δ-neighbourhood?
            dw = math.sqrt((nu[best, 0] - targets[p, 0]) ** 2 + (nu[best, 1] - targets[p, 1]) ** 2
                           + (nu[best, 2] - targets[p, 2]) ** 2)
            if dw > radii[p] + 1e-9:
                inside = False
        sigma = (1.0 - eta) * sigma
        if inside:
            break
    return winner, nu, e_used


# --------------------------------------------------------------------- order improvement

@njit(cache=True)
def _d(P, i, j, wz):
    """Distance for tour improvement: Euclidean if wz ≤ 0, else the cruise time metric
    max(|Δh|, wz·|Δz|) in units of horizontal metres (wz = v_hor / v_ver): a multirotor
    with separate limits flies a straight leg in max(Δh/v_hor, |Δz|/v_ver)."""
    if wz <= 0.0:
        return math.sqrt((P[i, 0] - P[j, 0]) ** 2 + (P[i, 1] - P[j, 1]) ** 2
                         + (P[i, 2] - P[j, 2]) ** 2)
    h = math.sqrt((P[i, 0] - P[j, 0]) ** 2 + (P[i, 1] - P[j, 1]) ** 2)
    return max(h, wz * abs(P[i, 2] - P[j, 2]))


@njit(cache=True)
def two_opt(P, order, max_passes, wz):
    """2-opt and Or-opt (segments of 1–3) on a closed tour of points P, order[0] fixed
    (distance :func:`_d` with weight ``wz``)."""
    n = order.shape[0]
    o = order.copy()
    if n < 4:
        return o
    for _ in range(max_passes):
        improved = False
        for i in range(0, n - 2):
            a = o[i]
            b = o[i + 1]
            dab = _d(P, a, b, wz)
            for j in range(i + 2, n):
                c = o[j]
                dd = o[(j + 1) % n]
                if dd == a:
                    continue
                delta = _d(P, a, c, wz) + _d(P, b, dd, wz) - dab - _d(P, c, dd, wz)
                if delta < -1e-10:
                    # reverse o[i+1..j]
                    lo = i + 1
                    hi = j
                    while lo < hi:
                        t = o[lo]
                        o[lo] = o[hi]
                        o[hi] = t
                        lo += 1
                        hi -= 1
                    improved = True
                    b = o[i + 1]
                    dab = _d(P, a, b, wz)
        # Or-opt: move a segment of length L (not containing position 0) elsewhere
        for L in range(1, 4):
            i = 1
            while i + L - 1 < n:
                s0 = o[i]
                s1 = o[i + L - 1]
                prv = o[i - 1]
                nxt = o[(i + L) % n]
                remove_gain = _d(P, prv, s0, wz) + _d(P, s1, nxt, wz) - _d(P, prv, nxt, wz)
                best = -1e-10
                best_j = -1
                best_rev = False
                for j in range(n):
                    # insert between o[j] and o[j+1], both outside the segment
                    if j >= i - 1 and j <= i + L - 1:
                        continue
                    x = o[j]
                    y = o[(j + 1) % n]
                    add1 = _d(P, x, s0, wz) + _d(P, s1, y, wz) - _d(P, x, y, wz)
                    add2 = _d(P, x, s1, wz) + _d(P, s0, y, wz) - _d(P, x, y, wz)
                    if add1 - remove_gain < best:
                        best = add1 - remove_gain
                        best_j = j
                        best_rev = False
                    if add2 - remove_gain < best:
                        best = add2 - remove_gain
                        best_j = j
                        best_rev = True
                if best_j >= 0:
                    seg = o[i:i + L].copy()
                    if best_rev:
                        seg = seg[::-1].copy()
                    rest = np.empty(n - L, np.int64)
                    k = 0
                    for q in range(n):
                        if q < i or q >= i + L:
                            rest[k] = o[q]
                            k += 1
                    # position of o[best_j] in rest
                    jj = best_j if best_j < i else best_j - L
                    newo = np.empty(n, np.int64)
                    k = 0
                    for q in range(jj + 1):
                        newo[k] = rest[q]
                        k += 1
                    for q in range(L):
                        newo[k] = seg[q]
                        k += 1
                    for q in range(jj + 1, n - L):
                        newo[k] = rest[q]
                        k += 1
                    o = newo
                    improved = True
                i += 1
        if not improved:
            break
    return o


@njit(cache=True)
def seat_waypoints(P, R, W, iters):
    """Move each waypoint to the point of its ball closest to the segment between its
    neighbours (the alternate location of a straight-line tour), ``iters`` sweeps."""
    n = P.shape[0]
    for _ in range(iters):
        for k in range(n):
            if R[k] <= 0.0:
                W[k, :] = P[k, :]
                continue
            a = W[(k - 1) % n]
            b = W[(k + 1) % n]
            ab = b - a
            L2 = ab[0] ** 2 + ab[1] ** 2 + ab[2] ** 2
            t = 0.0
            if L2 > 1e-18:
                t = ((P[k, 0] - a[0]) * ab[0] + (P[k, 1] - a[1]) * ab[1]
                     + (P[k, 2] - a[2]) * ab[2]) / L2
                t = min(1.0, max(0.0, t))
            q = a + t * ab
            d = math.sqrt((q[0] - P[k, 0]) ** 2 + (q[1] - P[k, 1]) ** 2 + (q[2] - P[k, 2]) ** 2)
            if d <= R[k]:
                W[k, :] = q
            else:
                W[k, :] = P[k, :] + (R[k] / d) * (q - P[k, :])
    return W


# ------------------------------------------------------------------- chain travel time

@njit(cache=True)
def _curve_ctrl(W, H, LA, LB, c):
    n = W.shape[0]
    c1 = (c + 1) % n
    p0 = W[c]
    p1 = W[c] + LA[c] * H[c]
    p2 = W[c1] - LB[c1] * H[c1]
    p3 = W[c1]
    return p0, p1, p2, p3


@njit(cache=True)
def sample_curves(W, H, LA, LB, curves, tgrid):
    """Samples of consecutive curves (joint samples shared, larger curvature kept)."""
    K = tgrid.shape[0] - 1
    m = curves.shape[0]
    N = m * K + 1
    n = W.shape[0]
    pos = np.empty((N, 3))
    tang = np.empty((N, 3))
    curv = np.empty((N, 3))
    for q in range(m):
        off = q * K
        k0 = 0.0
        k1 = 0.0
        k2 = 0.0
        if q > 0:
            k0 = curv[off, 0]
            k1 = curv[off, 1]
            k2 = curv[off, 2]
        # the control points of :func:`_curve_ctrl`, coordinate by coordinate
        c = curves[q]
        c1 = (c + 1) % n
        la = LA[c]
        lb = LB[c1]
        for j in range(K + 1):
            sample_at(W[c, 0], W[c, 1], W[c, 2],
                       W[c, 0] + la * H[c, 0], W[c, 1] + la * H[c, 1], W[c, 2] + la * H[c, 2],
                       W[c1, 0] - lb * H[c1, 0], W[c1, 1] - lb * H[c1, 1],
                       W[c1, 2] - lb * H[c1, 2],
                       W[c1, 0], W[c1, 1], W[c1, 2], tgrid[j], pos, tang, curv, off + j)
        if q > 0:
            if k0 ** 2 + k1 ** 2 + k2 ** 2 > \
                    curv[off, 0] ** 2 + curv[off, 1] ** 2 + curv[off, 2] ** 2:
                curv[off, 0] = k0
                curv[off, 1] = k1
                curv[off, 2] = k2
    return pos, tang, curv


@njit(cache=True)
def curves_time(W, H, LA, LB, curves, tgrid, v0, v1, zero_joints, lim):
    """Travel time over consecutive ``curves`` from speed v0 to v1; joints q (0 = start of
    curves[0]) with zero_joints[q] set are stops (home). Returns (time, speeds)."""
    pos, tang, curv = sample_curves(W, H, LA, LB, curves, tgrid)
    N = pos.shape[0]
    ds = np.empty(N - 1)
    for i in range(N - 1):
        ds[i] = math.sqrt((pos[i + 1, 0] - pos[i, 0]) ** 2 + (pos[i + 1, 1] - pos[i, 1]) ** 2
                          + (pos[i + 1, 2] - pos[i, 2]) ** 2)
    cap = speed_caps(tang, curv, lim[0], lim[1], lim[2], lim[3])
    K = tgrid.shape[0] - 1
    for q in range(zero_joints.shape[0]):
        if zero_joints[q]:
            cap[q * K] = 0.0
    v = profile_passes(ds, tang, curv, cap, v0, v1, lim[1], lim[3])
    return segment_times(ds, v).sum(), v


@njit(cache=True)
def chain_time(W, H, LA, LB, tgrid, lim):
    """Rest-to-rest time of the closed chain from home (index 0) around; joint speeds."""
    n = W.shape[0]
    curves = np.arange(n)
    zj = np.zeros(n + 1, np.bool_)
    zj[0] = True
    zj[n] = True
    t, v = curves_time(W, H, LA, LB, curves, tgrid, 0.0, 0.0, zj, lim)
    K = tgrid.shape[0] - 1
    vj = np.empty(n)
    for k in range(n):
        vj[k] = v[k * K]
    return t, vj


@njit(cache=True)
def _window_time(W, H, LA, LB, k, tgrid, vj, lim, full, curves, zj):
    """Time over the four curves around waypoint k between the joint speeds of the last
    full timing (``curves`` (4,) and ``zj`` (5,) are the caller's scratch arrays)."""
    n = W.shape[0]
    if full:
        t, _ = chain_time(W, H, LA, LB, tgrid, lim)
        return t
    zj[:] = False
    for q in range(4):
        curves[q] = (k - 2 + q) % n
    for q in range(1, 4):
        if (k - 2 + q) % n == 0:
            zj[q] = True
    v0 = vj[(k - 2) % n]
    v1 = vj[(k + 2) % n]
    t, _ = curves_time(W, H, LA, LB, curves, tgrid, v0, v1, zj, lim)
    return t


@njit(cache=True, inline="always")
def _sq3(dx, dy, dz):
    """dx² + dy² + dz², summed in the order of an array's .sum() (the same rounding)."""
    s = 0.0
    s += dx ** 2
    s += dy ** 2
    s += dz ** 2
    return s


@njit(cache=True)
def _set_heading(H, k, th, ps):
    c = math.cos(ps)
    H[k, 0] = c * math.cos(th)
    H[k, 1] = c * math.sin(th)
    H[k, 2] = math.sin(ps)


@njit(cache=True)
def curve_z_ok(W, H, LA, LB, c, zmin, zmax, monotone):
    """Curve c stays between its end altitudes (``monotone``; else within [zmin, zmax]):
    both inner control points lie in the band, so by the convex-hull property the whole
    curve does. Keeps the tour under the ceiling and, monotone, never dipping between
    vantage points (towards roofs and terrain)."""
    n = W.shape[0]
    c1 = (c + 1) % n
    lo = min(W[c, 2], W[c1, 2]) - 1e-9
    hi = max(W[c, 2], W[c1, 2]) + 1e-9
    if lo < zmin - 1e-9 or hi > zmax + 1e-9:
        return False
    if not monotone:
        lo = zmin - 1e-9
        hi = zmax + 1e-9
    z1 = W[c, 2] + LA[c] * H[c, 2]
    z2 = W[c1, 2] - LB[c1] * H[c1, 2]
    return lo <= z1 <= hi and lo <= z2 <= hi


@njit(cache=True)
def clamp_headings_z(W, TH, PS, LA, LB):
    """Smallest change of the elevations ψ that makes every curve z-monotone (ψ = 0 at
    a waypoint higher or lower than both neighbours)."""
    n = W.shape[0]
    for k in range(n):
        kn = (k + 1) % n
        kp = (k - 1) % n
        zk = W[k, 2]
        # outgoing: zk + la·s ∈ band(k, kn); incoming: zk − lb·s ∈ band(kp, k)
        lo = -1.0
        hi = 1.0
        if LA[k] > 0:
            a = (min(zk, W[kn, 2]) - zk) / LA[k]
            b = (max(zk, W[kn, 2]) - zk) / LA[k]
            lo = max(lo, a)
            hi = min(hi, b)
        if LB[k] > 0:
            a = (zk - max(zk, W[kp, 2])) / LB[k]
            b = (zk - min(zk, W[kp, 2])) / LB[k]
            lo = max(lo, a)
            hi = min(hi, b)
        sn = math.sin(PS[k])
        sn = min(max(sn, lo), hi)
        PS[k] = math.asin(min(1.0, max(-1.0, sn)))


@njit(cache=True)
def in_cone(W, P, k, cone_tan):
    """Waypoint k keeps its vantage point's footprint (flat ground): it is at least
    d_h / tan(α/2) above the point when d_h off it horizontally (cone_tan ≤ 0: no rule)."""
    if cone_tan <= 0.0:
        return True
    dh = math.sqrt((W[k, 0] - P[k, 0]) ** 2 + (W[k, 1] - P[k, 1]) ** 2)
    return W[k, 2] - P[k, 2] >= dh / cone_tan - 1e-12


@njit(cache=True)
def lio(W, P, R, TH, PS, LA, LB, tgrid, lim, max_sweeps, ang0, len0, pos_frac0, tol,
        zmin, zmax, monotone, cone_tan):
    """Local Iterative Optimisation of headings, tangent lengths and waypoint positions.

    Coordinate descent, waypoint after waypoint: each variable (θ_i, ψ_i, l_a^i, l_b^i,
    and the waypoint's x, y, z inside its δ-ball) is tried ± its step and kept when the
    travel time of the curves around w_i falls; the steps halve when a sweep gains less
    than ``tol`` (relative). Moves that would let a curve leave the altitude band of its
    end points (:func:`curve_z_ok`), a waypoint leave [zmin, zmax] or the coverage cone
    (:func:`in_cone`) are refused.
    Mutates the arrays in place; returns (time, sweeps).
    """
    n = W.shape[0]
    H = np.empty((n, 3))
    for k in range(n):
        _set_heading(H, k, TH[k], PS[k])
    full = n < 5
    ang = ang0
    lenf = len0
    posf = pos_frac0
    t_cur, vj = chain_time(W, H, LA, LB, tgrid, lim)
    wcurves = np.empty(4, np.int64)
    wzj = np.zeros(5, np.bool_)
    sweeps = 0
    for sw in range(max_sweeps):
        sweeps = sw + 1
        for k in range(n):
            base = _window_time(W, H, LA, LB, k, tgrid, vj, lim, full, wcurves, wzj)
            kp = (k - 1) % n
            kn = (k + 1) % n
            chord_out = math.sqrt(_sq3(W[kn, 0] - W[k, 0], W[kn, 1] - W[k, 1],
                                       W[kn, 2] - W[k, 2]))
            chord_in = math.sqrt(_sq3(W[k, 0] - W[kp, 0], W[k, 1] - W[kp, 1],
                                      W[k, 2] - W[kp, 2]))
            nvar = 7 if R[k] > 0.0 else 4
            for var in range(nvar):
                for sgn in (1.0, -1.0):
                    if var == 0:
                        old = TH[k]
                        TH[k] = old + sgn * ang
                        _set_heading(H, k, TH[k], PS[k])
                    elif var == 1:
                        old = PS[k]
                        nv = old + sgn * ang
                        if nv > 1.5 or nv < -1.5:
                            continue
                        PS[k] = nv
                        _set_heading(H, k, TH[k], PS[k])
                    elif var == 2:
                        old = LA[k]
                        nv = old * (1.0 + sgn * lenf)
                        if nv < 1e-3 or nv > max(chord_out, 1e-3):
                            continue
                        LA[k] = nv
                    elif var == 3:
                        old = LB[k]
                        nv = old * (1.0 + sgn * lenf)
                        if nv < 1e-3 or nv > max(chord_in, 1e-3):
                            continue
                        LB[k] = nv
                    else:
                        a = var - 4
                        old = W[k, a]
                        W[k, a] = old + sgn * posf * R[k]
                        d = math.sqrt(_sq3(W[k, 0] - P[k, 0], W[k, 1] - P[k, 1],
                                           W[k, 2] - P[k, 2]))
                        if d > R[k] or not in_cone(W, P, k, cone_tan):
                            W[k, a] = old
                            continue
                    feasible = (curve_z_ok(W, H, LA, LB, kp, zmin, zmax, monotone)
                                and curve_z_ok(W, H, LA, LB, k, zmin, zmax, monotone))
                    t = _window_time(W, H, LA, LB, k, tgrid, vj, lim, full, wcurves,
                                     wzj) if feasible \
                        else _INF
                    if t < base - 1e-12:
                        base = t
                        break
                    # revert
                    if var == 0:
                        TH[k] = old
                        _set_heading(H, k, TH[k], PS[k])
                    elif var == 1:
                        PS[k] = old
                        _set_heading(H, k, TH[k], PS[k])
                    elif var == 2:
                        LA[k] = old
                    elif var == 3:
                        LB[k] = old
                    else:
                        W[k, var - 4] = old
        t_new, vj = chain_time(W, H, LA, LB, tgrid, lim)
        gain = (t_cur - t_new) / max(t_cur, 1e-12)
        t_cur = t_new
        if gain < tol:
            ang *= 0.5
            lenf *= 0.5
            posf *= 0.5
            if ang < 1e-3:
                break
    return t_cur, sweeps


@njit(cache=True)
def tour_cost(P, o, wz):
    n = o.shape[0]
    c = 0.0
    for i in range(n):
        c += _d(P, o[i], o[(i + 1) % n], wz)
    return c


@njit(cache=True)
def iterated_local_search(P, order, kicks, wz, seed):
    """Iterated 2-opt/Or-opt: ``kicks`` double-bridge perturbations of the best tour, each
    followed by local search, kept when shorter (distance of :func:`_d`). order[0] stays
    first. Deterministic for ``seed`` (numba's own generator)."""
    np.random.seed(seed)
    n = order.shape[0]
    best = two_opt(P, order, 50, wz)
    if n < 8:
        return best
    bc = tour_cost(P, best, wz)
    for _ in range(kicks):
        # three cut points 1 ≤ a < b < c < n: best = S A B C  ->  S B A C ... (double bridge)
        a = 1 + np.random.randint(0, n - 3)
        b = a + 1 + np.random.randint(0, n - a - 2)
        c = b + 1 + np.random.randint(0, n - b - 1)
        cand = np.empty(n, np.int64)
        k = 0
        for q in range(0, a):
            cand[k] = best[q]
            k += 1
        for q in range(b, c):
            cand[k] = best[q]
            k += 1
        for q in range(a, b):
            cand[k] = best[q]
            k += 1
        for q in range(c, n):
            cand[k] = best[q]
            k += 1
        cand = two_opt(P, cand, 50, wz)
        cc = tour_cost(P, cand, wz)
        if cc < bc - 1e-9:
            best = cand
            bc = cc
    return best


# ------------------------------------------------ neighbour-list 2-opt / Or-opt with ILS

@njit(cache=True)
def _reverse(t, pos, i, j):
    """Reverse the cyclic stretch of positions i..j (inclusive, forward)."""
    n = t.shape[0]
    L = (j - i) % n + 1
    for k in range(L // 2):
        a = (i + k) % n
        b = (j - k) % n
        ca = t[a]
        cb = t[b]
        t[a] = cb
        t[b] = ca
        pos[cb] = a
        pos[ca] = b


@njit(cache=True)
def _local_search(P, t, pos, nbr, wz, queue, inq, qlen):
    """2-opt + Or-opt(1..3) with neighbour lists, from a queue of cities (don't-look bits).
    Returns the final queue length (0)."""
    n = t.shape[0]
    K = nbr.shape[1]
    head = 0
    while qlen > 0:
        a = queue[head]
        head = (head + 1) % n
        qlen -= 1
        inq[a] = False
        improved = True
        while improved:
            improved = False
            # 2-opt, both directions
            for dirn in range(2):
                pa = pos[a]
                if dirn == 0:
                    b = t[(pa + 1) % n]
                else:
                    b = t[(pa - 1) % n]
                dab = _d(P, a, b, wz)
                for q in range(K):
                    c = nbr[a, q]
                    dac = _d(P, a, c, wz)
                    if dac >= dab:
                        break
                    pc = pos[c]
                    if dirn == 0:
                        d = t[(pc + 1) % n]
                    else:
                        d = t[(pc - 1) % n]
                    if c == b or d == a:
                        continue
                    gain = dab + _d(P, c, d, wz) - dac - _d(P, b, d, wz)
                    if gain > 1e-10:
                        if dirn == 0:
                            # a b ... c d -> a c ... b d : reverse b..c
                            i = pos[b]
                            j = pos[c]
                        else:
                            # d c ... b a -> d b ... c a : reverse c..b
                            i = pos[c]
                            j = pos[b]
                        L = (j - i) % n + 1
                        if 2 * L > n:
                            i, j = (j + 1) % n, (i - 1) % n
                        _reverse(t, pos, i, j)
                        for x in (a, b, c, d):
                            if not inq[x]:
                                inq[x] = True
                                queue[(head + qlen) % n] = x
                                qlen += 1
                        improved = True
                        break
                if improved:
                    break
            if improved:
                continue
            # Or-opt: move the segment of L cities starting at a (forward) elsewhere
            for L in range(1, 4):
                if L + 2 >= n:
                    break
                ps = pos[a]
                s1 = a
                s2 = t[(ps + L - 1) % n]
                p = t[(ps - 1) % n]
                nx = t[(ps + L) % n]
                g1 = _d(P, p, s1, wz) + _d(P, s2, nx, wz) - _d(P, p, nx, wz)
                if g1 <= 1e-10:
                    continue
                best = 1e-10
                bc = -1
                brev = False
                for end in range(2):
                    e0 = s1 if end == 0 else s2
                    for q in range(K):
                        c = nbr[e0, q]
                        if _d(P, e0, c, wz) >= g1:
                            break
                        # c must be outside the segment, and so must its successor
                        off = (pos[c] - ps) % n
                        if off < L:
                            continue
                        e = t[(pos[c] + 1) % n]
                        offe = (pos[e] - ps) % n
                        if offe < L:
                            continue
                        dce = _d(P, c, e, wz)
                        add1 = _d(P, c, s1, wz) + _d(P, s2, e, wz) - dce
                        add2 = _d(P, c, s2, wz) + _d(P, s1, e, wz) - dce
                        if g1 - add1 > best:
                            best = g1 - add1
                            bc = c
                            brev = False
                        if g1 - add2 > best:
                            best = g1 - add2
                            bc = c
                            brev = True
                if bc >= 0:
                    # the segment, reversed if brev, goes just after city bc
                    move_segment(t, pos, ps, L, pos[bc], brev)
                    for x in (p, nx, s1, s2, bc):
                        if not inq[x]:
                            inq[x] = True
                            queue[(head + qlen) % n] = x
                            qlen += 1
                    improved = True
                    break
    return qlen


@njit(cache=True)
def ils_neighbour_lists(P, order, nbr, kicks, wz, seed):
    """Iterated local search: neighbour-list 2-opt/Or-opt, then ``kicks`` local segment
    swaps (a double bridge within a window of ≤ 50 positions), each re-optimised around
    the cut points and kept when shorter. The result starts with order[0]."""
    np.random.seed(seed)
    n = order.shape[0]
    first = order[0]
    t = order.copy()
    if n < 8:
        return two_opt(P, t, 50, wz)
    pos = np.empty(n, np.int64)
    for k in range(n):
        pos[t[k]] = k
    queue = np.empty(n, np.int64)
    inq = np.zeros(n, np.bool_)
    for k in range(n):
        queue[k] = t[k]
        inq[t[k]] = True
    _local_search(P, t, pos, nbr, wz, queue, inq, n)
    best = t.copy()
    bc = tour_cost(P, t, wz)
    W = min(50, n // 4)
    for _ in range(kicks):
        p1 = np.random.randint(0, n)
        l1 = 1 + np.random.randint(0, W)
        l2 = 1 + np.random.randint(0, W)
        # positions p1+1 .. p1+l1 (B) and the next l2 (C) swap places: A B C D -> A C B D
        seg = np.empty(l1 + l2, np.int64)
        for k in range(l2):
            seg[k] = t[(p1 + 1 + l1 + k) % n]
        for k in range(l1):
            seg[l2 + k] = t[(p1 + 1 + k) % n]
        for k in range(l1 + l2):
            idx = (p1 + 1 + k) % n
            t[idx] = seg[k]
            pos[seg[k]] = idx
        qlen = 0
        for idx in (p1, p1 + 1, p1 + l2, p1 + l2 + 1, p1 + l1 + l2, p1 + l1 + l2 + 1):
            x = t[idx % n]
            if not inq[x]:
                inq[x] = True
                queue[qlen] = x
                qlen += 1
        _local_search(P, t, pos, nbr, wz, queue, inq, qlen)
        c = tour_cost(P, t, wz)
        if c < bc - 1e-9:
            bc = c
            best[:] = t
        else:
            t[:] = best
            for k in range(n):
                pos[t[k]] = k
    # rotate so that the fixed first city leads
    out = np.empty(n, np.int64)
    k0 = 0
    for k in range(n):
        if best[k] == first:
            k0 = k
    for k in range(n):
        out[k] = best[(k0 + k) % n]
    return out
