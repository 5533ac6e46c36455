"""Deterministic symmetric TSP local search (numba): 2-opt and Or-opt with neighbour lists
and don't-look bits, inside an iterated local search of segment-local double-bridge kicks
from a seeded generator. Every budget is a count (kicks), never a clock, so the same input
and seed give the same tour on any machine under any load.
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _tour_cost(D, t):
    n = len(t)
    s = 0.0
    for i in range(n):
        s += D[t[i], t[(i + 1) % n]]
    return s


@njit(cache=True)
def _reverse(t, pos, i, j):
    """Reverse the tour between positions i..j (inclusive, cyclic, i to j forwards)."""
    n = len(t)
    length = (j - i) % n + 1
    for k in range(length // 2):
        a = (i + k) % n
        b = (j - k) % n
        ca, cb = t[a], t[b]
        t[a], t[b] = cb, ca
        pos[cb], pos[ca] = a, b


@njit(cache=True)
def move_segment(t, pos, i, L, j, rev):
    """Move the L cities at positions i..i+L-1 to just after position j (j outside the
    segment), reversed if ``rev``. Rebuilds the order from the segment's end onwards."""
    n = len(t)
    seg = np.empty(L, np.int64)
    for k in range(L):
        seg[k] = t[(i + k) % n]
    rest = np.empty(n - L, np.int64)
    for k in range(n - L):
        rest[k] = t[(i + L + k) % n]
    out = np.empty(n, np.int64)
    m = 0
    for k in range(n - L):
        out[m] = rest[k]
        m += 1
        if rest[k] == t[j]:
            for q in range(L):
                out[m] = seg[L - 1 - q] if rev else seg[q]
                m += 1
    for k in range(n):
        t[k] = out[k]
        pos[out[k]] = k


@njit(cache=True)
def _local_search(D, t, pos, nbr, active, eps):
    """2-opt and Or-opt (segments of 1–3) until no improving move from an active city."""
    n = len(t)
    K = nbr.shape[1]
    stack = np.empty(n * 8 + 16, np.int64)
    top = 0
    for c in range(n):
        if active[c]:
            stack[top] = c
            top += 1
    while top > 0:
        top -= 1
        a = stack[top]
        active[a] = False
        improved = False
        for direction in range(2):
            pa = pos[a]
            if direction == 0:
                b = t[(pa + 1) % n]
            else:
                b = t[(pa - 1) % n]
            dab = D[a, b]
            for k in range(K):
                c = nbr[a, k]
                dac = D[a, c]
                if dac >= dab - eps:
                    break
                pc = pos[c]
                if direction == 0:
                    d = t[(pc + 1) % n]
                else:
                    d = t[(pc - 1) % n]
                if c == b or d == a:
                    continue
                delta = dac + D[b, d] - dab - D[c, d]
                if delta < -eps:
                    if direction == 0:  # a b ... c d  ->  a c ... b d
                        _reverse(t, pos, (pa + 1) % n, pc)
                    else:               # d c ... b a  ->  d b ... c a
                        _reverse(t, pos, pc, (pa - 1) % n)
                    for x in (a, b, c, d):
                        if not active[x]:
                            active[x] = True
                            stack[top] = x
                            top += 1
                    improved = True
                    break
            if improved:
                break
        if improved:
            continue
        # Or-opt: move the segment of L cities starting at a (forwards) next to a neighbour
        for L in range(1, 4):
            if L >= n - 2:
                break
            pa = pos[a]
            p = t[(pa - 1) % n]
            e = t[(pa + L - 1) % n]
            q = t[(pa + L) % n]
            remove_gain = D[p, a] + D[e, q] - D[p, q]
            for end in range(2):
                x0 = a if end == 0 else e
                for k in range(K):
                    c = nbr[x0, k]
                    if D[x0, c] >= remove_gain - eps:
                        break
                    pc = pos[c]
                    if (pc - pa) % n < L:  # inside the segment
                        continue
                    for side in range(2):
                        # insert between c and its successor (side 0) or predecessor (side 1)
                        if side == 0:
                            u, v, pu = c, t[(pc + 1) % n], pc
                        else:
                            u, v, pu = t[(pc - 1) % n], c, (pc - 1) % n
                        if (pos[v] - pa) % n < L or (pos[u] - pa) % n < L:
                            continue
                        # the segment goes u -> (x0 next to c) -> v
                        if side == 0:
                            first, last = x0, (e if x0 == a else a)
                        else:
                            last, first = x0, (e if x0 == a else a)
                        add = D[u, first] + D[last, v] - D[u, v]
                        if add - remove_gain < -eps:
                            rev = first != a
                            move_segment(t, pos, pa, L, pu, rev)
                            for x in (a, e, p, q, u, v):
                                if not active[x]:
                                    active[x] = True
                                    stack[top] = x
                                    top += 1
                            improved = True
                            break
                    if improved:
                        break
                if improved:
                    break
            if improved:
                break


@njit(cache=True)
def _double_bridge(t, pos, rng_state, window):
    """Segment-local double bridge: A B C D -> A C B D with B, C within ``window``."""
    n = len(t)
    w = min(window, n - 1)
    # xorshift64*: the kicks depend only on the seed
    s = rng_state[0]
    s ^= s >> np.uint64(12)
    s ^= s << np.uint64(25)
    s ^= s >> np.uint64(27)
    rng_state[0] = s
    r = s * np.uint64(2685821657736338717)
    i = int(r % np.uint64(n))
    l1 = 1 + int((r >> np.uint64(20)) % np.uint64(max(1, w // 2)))
    l2 = 1 + int((r >> np.uint64(40)) % np.uint64(max(1, w // 2)))
    if l1 + l2 >= n - 1:
        return
    out = np.empty(n, np.int64)
    m = 0
    for k in range(l2):
        out[m] = t[(i + 1 + l1 + k) % n]
        m += 1
    for k in range(l1):
        out[m] = t[(i + 1 + k) % n]
        m += 1
    for k in range(l1 + l2):
        c = out[k]
        t[(i + 1 + k) % n] = c
        pos[c] = (i + 1 + k) % n


@njit(cache=True)
def ils_tour(D, t0, nbr, kicks, seed):
    """Local search from ``t0``, then ``kicks`` double-bridge kicks (each followed by a
    local search from the cut points, kept if no longer)."""
    n = len(t0)
    t = t0.copy()
    pos = np.empty(n, np.int64)
    for k in range(n):
        pos[t[k]] = k
    eps = 1e-9 * max(1.0, D.max())
    active = np.ones(n, np.bool_)
    _local_search(D, t, pos, nbr, active, eps)
    best = _tour_cost(D, t)
    bt = t.copy()
    rng = np.empty(1, np.uint64)
    rng[0] = np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(0x2545F4914F6CDD1D)
    if rng[0] == 0:
        rng[0] = np.uint64(1)
    window = 50
    for _ in range(kicks):
        _double_bridge(t, pos, rng, window)
        active[:] = False
        # wake the cities whose neighbours the kick changed
        for k in range(n):
            if t[k] != bt[k]:
                active[t[k]] = True
                active[t[(k - 1) % n]] = True
                active[t[(k + 1) % n]] = True
        _local_search(D, t, pos, nbr, active, eps)
        c = _tour_cost(D, t)
        if c < best - eps:
            best = c
            bt[:] = t
        else:
            t[:] = bt
            for k in range(n):
                pos[t[k]] = k
    return bt
