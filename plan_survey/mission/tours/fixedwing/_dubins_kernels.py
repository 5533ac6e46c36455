"""Compiled (numba) Dubins length kernels: the same closed forms as ``dubins._words_normalised``
(checked equal in tests/test_dubins.py), for the planners' inner loops where numpy's
per-call overhead dominates (thousands of short calls per tour).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

TWO_PI = 2.0 * math.pi


@njit(cache=True, inline="always")
def mod_two_pi(a):
    """a mod 2π in [0, 2π), radians (values within 1e-9 of 2π give 0)."""
    m = a - TWO_PI * math.floor(a / TWO_PI)
    if m > TWO_PI - 1e-9 or m < 0.0:
        return 0.0
    return m


@njit(cache=True)
def dubins_len(x0, y0, h0, x1, y1, h1, rho):
    """Shortest Dubins path length (m) from (x0, y0, h0) to (x1, y1, h1) with radius rho."""
    dx = x1 - x0
    dy = y1 - y0
    d = math.sqrt(dx * dx + dy * dy) / rho
    th = math.atan2(dy, dx) if d > 0.0 else 0.0
    a = mod_two_pi(h0 - th)
    b = mod_two_pi(h1 - th)
    sa = math.sin(a)
    sb = math.sin(b)
    ca = math.cos(a)
    cb = math.cos(b)
    cab = math.cos(a - b)
    d2 = d * d
    best = math.inf
    # LSL
    p2 = 2.0 + d2 - 2.0 * cab + 2.0 * d * (sa - sb)
    if p2 >= -1e-12:
        if p2 < 1e-14:
            v = mod_two_pi(b - a)
        else:
            tmp = math.atan2(cb - ca, d + sa - sb)
            v = mod_two_pi(-a + tmp) + math.sqrt(p2) + mod_two_pi(b - tmp)
        best = min(best, v)
    # RSR
    p2 = 2.0 + d2 - 2.0 * cab + 2.0 * d * (sb - sa)
    if p2 >= -1e-12:
        if p2 < 1e-14:
            v = mod_two_pi(a - b)
        else:
            tmp = math.atan2(ca - cb, d - sa + sb)
            v = mod_two_pi(a - tmp) + math.sqrt(p2) + mod_two_pi(-b + tmp)
        best = min(best, v)
    # LSR
    p2 = -2.0 + d2 + 2.0 * cab + 2.0 * d * (sa + sb)
    if p2 >= -1e-12:
        p = math.sqrt(max(p2, 0.0))
        tmp = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
        v = mod_two_pi(-a + tmp) + p + mod_two_pi(-b + tmp)
        best = min(best, v)
    # RSL
    p2 = -2.0 + d2 + 2.0 * cab - 2.0 * d * (sa + sb)
    if p2 >= -1e-12:
        p = math.sqrt(max(p2, 0.0))
        tmp = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
        v = mod_two_pi(a - tmp) + p + mod_two_pi(b - tmp)
        best = min(best, v)
    # RLR
    c = (6.0 - d2 + 2.0 * cab + 2.0 * d * (sa - sb)) / 8.0
    if abs(c) <= 1.0:
        phi = math.atan2(ca - cb, d - sa + sb)
        p = mod_two_pi(TWO_PI - math.acos(c))
        t = mod_two_pi(a - phi + p / 2.0)
        v = t + p + mod_two_pi(a - b - t + p)
        best = min(best, v)
    # LRL
    c = (6.0 - d2 + 2.0 * cab + 2.0 * d * (sb - sa)) / 8.0
    if abs(c) <= 1.0:
        phi = math.atan2(ca - cb, d + sa - sb)
        p = mod_two_pi(TWO_PI - math.acos(c))
        t = mod_two_pi(-a - phi + p / 2.0)
        v = t + p + mod_two_pi(b - a - t + p)
        best = min(best, v)
    return best * rho


@njit(cache=True)
def lengths_flat(q0, q1, rho):
    """Row-wise lengths for (N, 3) pose arrays."""
    n = q0.shape[0]
    out = np.empty(n)
    for i in range(n):
        out[i] = dubins_len(q0[i, 0], q0[i, 1], q0[i, 2], q1[i, 0], q1[i, 1], q1[i, 2], rho)
    return out


@njit(cache=True)
def lengths_matrix(A, B, rho):
    """(len(A), len(B)) matrix of lengths from every pose of A to every pose of B."""
    out = np.empty((A.shape[0], B.shape[0]))
    for i in range(A.shape[0]):
        for j in range(B.shape[0]):
            out[i, j] = dubins_len(A[i, 0], A[i, 1], A[i, 2], B[j, 0], B[j, 1], B[j, 2], rho)
    return out


@njit(cache=True)
def seq_length(poses, rho, closed):
    """Sum of lengths along the (k, 3) pose sequence, closed back to the first if asked."""
    k = poses.shape[0]
    tot = 0.0
    for i in range(k - 1):
        tot += dubins_len(poses[i, 0], poses[i, 1], poses[i, 2],
                          poses[i + 1, 0], poses[i + 1, 1], poses[i + 1, 2], rho)
    if closed and k > 1:
        tot += dubins_len(poses[k - 1, 0], poses[k - 1, 1], poses[k - 1, 2],
                          poses[0, 0], poses[0, 1], poses[0, 2], rho)
    return tot
