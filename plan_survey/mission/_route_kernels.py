"""Numba kernel of the sorties' route local search (mission/sorties.py): a route's estimated
time counted with its corners, which a TSP on leg times cannot see (s, m, m/s)."""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def corner_penalty(ax, ay, bx, by, cx, cy, v, acc, accept_share, lateral_share, accept_m):
    """sorties.corner_penalty_s, compiled: (v − v_c)² / (acc·v), v_c the corner speed of
    flight_time.corner_pass_speed_m_s at waypoint b between a and c."""
    ux, uy = bx - ax, by - ay
    wx, wy = cx - bx, cy - by
    nu = math.sqrt(ux * ux + uy * uy)
    nw = math.sqrt(wx * wx + wy * wy)
    if nu <= 1e-6 or nw <= 1e-6:
        vc = 0.0
    else:
        c = (ux * wx + uy * wy) / (nu * nw)
        c = min(1.0, max(-1.0, c))
        half = 0.5 * math.acos(c)
        if half >= 0.5 * math.pi - 1e-9:
            vc = 0.0
        elif half <= 1e-9:
            vc = v
        else:
            sag = 1.0 / math.cos(half) - 1.0
            vc = v
            if sag > 0.0:
                vc = min(vc, math.sqrt(acc * accept_share * accept_m / sag))
            vc = min(vc, math.sqrt(lateral_share * acc * 0.5 * min(nu, nw) / math.tan(half)))
    return (v - vc) * (v - vc) / (acc * v)


@njit(cache=True)
def route_cost(r, xy, D, t_out, t_back, v, acc, accept_share, lateral_share, accept_m):
    """sorties._route_estimate_s of route r (local indices): out, legs D, the corners at
    its inner points, back."""
    m = r.shape[0]
    t = t_out[r[0]] + t_back[r[m - 1]]
    for k in range(m - 1):
        t += D[r[k], r[k + 1]]
    for k in range(1, m - 1):
        a, b, c = r[k - 1], r[k], r[k + 1]
        t += corner_penalty(xy[a, 0], xy[a, 1], xy[b, 0], xy[b, 1], xy[c, 0], xy[c, 1],
                            v, acc, accept_share, lateral_share, accept_m)
    return t


@njit(cache=True)
def improve_route(r0, xy, D, t_out, t_back, v, acc, accept_share, lateral_share, accept_m,
                  max_passes):
    """First-improvement local search on route r0 with :func:`route_cost`: segment
    reversals (2-opt) and moves of segments of 1–3 points, reversed or not (Or-opt),
    until a pass finds nothing or ``max_passes``. Returns (route, cost)."""
    r = r0.copy()
    m = r.shape[0]
    best = route_cost(r, xy, D, t_out, t_back, v, acc, accept_share, lateral_share, accept_m)
    if m < 3:
        return r, best
    trial = np.empty_like(r)
    for _ in range(max_passes):
        improved = False
        for i in range(m - 1):
            for j in range(i + 1, m):
                for k in range(m):
                    trial[k] = r[k]
                for k in range(j - i + 1):
                    trial[i + k] = r[j - k]
                c = route_cost(trial, xy, D, t_out, t_back, v, acc, accept_share,
                               lateral_share, accept_m)
                if c < best - 1e-9:
                    best = c
                    for k in range(m):
                        r[k] = trial[k]
                    improved = True
        for seg in range(1, 4):
            for i in range(m - seg + 1):
                for pos in range(m - seg + 1):
                    if pos == i:
                        continue
                    for rev in range(2):
                        # r without r[i:i+seg], the segment inserted before position pos
                        q = 0
                        for k in range(m):
                            if k == i:
                                continue
                            if i < k < i + seg:
                                continue
                            if q == pos:
                                for s in range(seg):
                                    trial[q] = r[i + seg - 1 - s] if rev else r[i + s]
                                    q += 1
                            trial[q] = r[k]
                            q += 1
                        if q == pos:
                            for s in range(seg):
                                trial[q] = r[i + seg - 1 - s] if rev else r[i + s]
                                q += 1
                        c = route_cost(trial, xy, D, t_out, t_back, v, acc, accept_share,
                                       lateral_share, accept_m)
                        if c < best - 1e-9:
                            best = c
                            for k in range(m):
                                r[k] = trial[k]
                            improved = True
        if not improved:
            break
    return r, best
