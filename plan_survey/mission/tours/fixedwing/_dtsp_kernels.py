"""Compiled local search for the sampled Dubins TSP with neighbourhoods (``dtsp.DTSPNSolver``).

Each node has S candidate poses ``states[node, s]`` (positions in its disc × a heading grid,
position-major so ``flip[s]`` — the same position, heading + π — is a permutation of the
grid). A tour is ``seq`` (node order, cyclic, ``seq[0]`` never moves) and ``st[node]`` (the
chosen state). A move (2-opt reversal or Or-opt relocation) is scored exactly on the chain
of tour it changes: the nodes within ``w`` legs of a changed leg get their states re-chosen
by dynamic programming, the others keep theirs (reversed nodes take the flipped state, whose
legs have the same length: a Dubins path read backwards with headings flipped is one). Leg
lengths between a node and its K nearest neighbours are tabulated (``table[i, kk, s, r]``
for ``nb[i, kk]``; no ``nb`` columns: a dense table of all pairs), others computed once
and cached in a bounded pool.

``geo`` is ``[ρ]``, or ``[ρ, lead_0, …, lead_{m-1}]`` for passes flown straight: a leg from
node i to node j is then flown straight ``lead_i`` on i's heading, the Dubins path, and
straight ``lead_j`` into j on its heading (:func:`leg_len`) — unless the Dubins path is one
straight already. Read backwards with headings flipped that is the same leg, as a Dubins
path is, so the flip rule above still holds.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._dubins_kernels import dubins_len


@njit(cache=True, inline="always")
def leg_len(i, ax, ay, ah, j, bx, by, bh, geo):
    """Length (m) of the leg from node i's pose to node j's (see the module docstring)."""
    rho = geo[0]
    d = dubins_len(ax, ay, ah, bx, by, bh, rho)
    if geo.shape[0] == 1:
        return d
    la = geo[1 + i]
    lb = geo[1 + j]
    if la == 0.0 and lb == 0.0:
        return d
    if d <= math.hypot(bx - ax, by - ay) + 1e-6 * max(1.0, d):
        return d                  # one straight: the pass is in line already
    return la + lb + dubins_len(ax + la * math.cos(ah), ay + la * math.sin(ah), ah,
                                bx - lb * math.cos(bh), by - lb * math.sin(bh), bh, rho)


@njit(cache=True)
def leg_matrix(i, A, j, B, geo):
    """(len(A), len(B)) leg lengths from node i's poses ``A`` to node j's poses ``B``."""
    out = np.empty((A.shape[0], B.shape[0]))
    for s in range(A.shape[0]):
        for r in range(B.shape[0]):
            out[s, r] = leg_len(i, A[s, 0], A[s, 1], A[s, 2], j, B[r, 0], B[r, 1], B[r, 2], geo)
    return out


@njit(cache=True)
def build_dense_table(states, geo):
    m, S, _ = states.shape
    table = np.empty((m, m, S, S))
    for i in range(m):
        for j in range(m):
            for s in range(S):
                a = states[i, s]
                for r in range(S):
                    b = states[j, r]
                    table[i, j, s, r] = leg_len(i, a[0], a[1], a[2], j, b[0], b[1], b[2], geo)
    return table


@njit(cache=True)
def build_table(states, nb, geo):
    m, S, _ = states.shape
    K = nb.shape[1]
    table = np.empty((m, K, S, S))
    for i in range(m):
        for kk in range(K):
            j = nb[i, kk]
            if j < 0:
                continue
            for s in range(S):
                a = states[i, s]
                for r in range(S):
                    b = states[j, r]
                    table[i, kk, s, r] = leg_len(i, a[0], a[1], a[2], j, b[0], b[1], b[2], geo)
    return table


@njit(cache=True, inline="always")
def _nb_index(a, b, nb):
    if nb.shape[1] == 0:          # dense table: table[a, b]
        return b
    for kk in range(nb.shape[1]):
        if nb[a, kk] == b:
            return kk
    return -1


@njit(cache=True, inline="always")
def _cost(i, s, j, r, states, nb, table, geo, cache, pool):
    kk = _nb_index(i, j, nb)
    if kk >= 0:
        return table[i, kk, s, r]
    key = i * states.shape[0] + j
    if key in cache:
        return pool[cache[key], s, r]
    a = states[i, s]
    b = states[j, r]
    return leg_len(i, a[0], a[1], a[2], j, b[0], b[1], b[2], geo)


@njit(cache=True)
def tour_cost(seq, st, states, nb, table, geo, cache, pool):
    k = seq.shape[0]
    tot = 0.0
    for t in range(k):
        a = seq[t]
        b = seq[(t + 1) % k]
        tot += _cost(a, st[a], b, st[b], states, nb, table, geo, cache, pool)
    return tot


@njit(cache=True)
def _leg_matrix(a, b, states, nb, table, geo, scratch, cache, pool, cnt):
    """The (S, S) leg-length matrix a -> b: a table view, a cached matrix, or computed (and
    cached while the pool has room)."""
    kk = _nb_index(a, b, nb)
    if kk >= 0:
        return table[a, kk]
    key = a * states.shape[0] + b
    if key in cache:
        return pool[cache[key]]
    out = scratch
    if cnt[0] < pool.shape[0]:
        slot = cnt[0]
        cnt[0] += 1
        cache[key] = slot
        out = pool[slot]
    S = states.shape[1]
    for s in range(S):
        p = states[a, s]
        for r in range(S):
            q = states[b, r]
            out[s, r] = leg_len(a, p[0], p[1], p[2], b, q[0], q[1], q[2], geo)
    return out


@njit(cache=True)
def _chain_dp(nodes, fixed, L, states, nb, table, geo, out, cache, pool, cnt):
    """Min cost along chain elements 0..L-1; ``fixed[t]`` is the state of element t or -1
    (free: any of the S states). Elements 0 and L-1 must be fixed. Writes chosen states."""
    S = states.shape[1]
    cost = np.empty(S)
    newc = np.empty(S)
    scratch = np.empty((S, S))
    back = np.full((L, S), -1, np.int64)
    prev_free = False
    prev_state = fixed[0]
    cur = 0.0
    for t in range(1, L):
        a = nodes[t - 1]
        b = nodes[t]
        if fixed[t] >= 0 and not prev_free:
            cur = cur + _cost(a, prev_state, b, fixed[t], states, nb, table, geo, cache, pool)
            prev_state = fixed[t]
            continue
        if fixed[t] >= 0:
            # free -> fixed: one column of the leg matrix
            r = fixed[t]
            best = math.inf
            arg = -1
            M = _leg_matrix(a, b, states, nb, table, geo, scratch, cache, pool, cnt)
            for s in range(S):
                v = cost[s] + M[s, r]
                if v < best:
                    best = v
                    arg = s
            back[t, 0] = arg
            cur = best
            prev_free = False
            prev_state = r
        elif prev_free:
            M = _leg_matrix(a, b, states, nb, table, geo, scratch, cache, pool, cnt)
            for r in range(S):
                newc[r] = math.inf
            for s in range(S):
                cs = cost[s]
                for r in range(S):
                    v = cs + M[s, r]
                    if v < newc[r]:
                        newc[r] = v
                        back[t, r] = s
            for r in range(S):
                cost[r] = newc[r]
            prev_free = True
        else:
            # fixed -> free: one row
            M = _leg_matrix(a, b, states, nb, table, geo, scratch, cache, pool, cnt)
            for r in range(S):
                cost[r] = cur + M[prev_state, r]
            prev_free = True
    total = cur
    for t in range(L):
        out[t] = fixed[t]
    t = L - 1
    while t > 0:
        if fixed[t - 1] < 0:
            idx = 0 if fixed[t] >= 0 else out[t]
            out[t - 1] = back[t, idx]
        t -= 1
    return total


@njit(cache=True)
def _mark_free(free, L, e, w):
    lo = max(1, e - (w - 1))
    hi = min(L - 2, e + (w - 1))
    for t in range(lo, hi + 1):
        free[t] = True


@njit(cache=True)
def _apply_relocation(seq, st, pos, ec, p, cpos, v, nodes, out, c, nodes2, out2, c2,
                      states, nb, table, geo, cache, pool):
    """Apply an accepted Or-opt move in place: node ``v`` moves from position ``p`` to just
    after position ``cpos``; the chain-DP states ``out[:c]`` of ``nodes[:c]`` and
    ``out2[:c2]`` of ``nodes2[:c2]`` are written (``c2 = 0`` when the move was scored as one
    chain); positions and edge costs are updated where they can have changed.

    Only positions lo..hi of ``seq`` move (by one), and the chains' nodes lie within w + 1
    of that range, so the edges lo-w-3 .. hi+w+2 (cyclically) are the only ones whose cost
    can change: recomputing just those is O(w + |cpos - p|) instead of O(k), same values."""
    k = seq.shape[0]
    if cpos > p:
        for q in range(p, cpos):
            seq[q] = seq[q + 1]
        seq[cpos] = v
        lo, hi = p, cpos
    else:
        for q in range(p, cpos + 1, -1):
            seq[q] = seq[q - 1]
        seq[cpos + 1] = v
        lo, hi = cpos + 1, p
    for t in range(c):
        st[nodes[t]] = out[t]
    for t in range(c2):
        st[nodes2[t]] = out2[t]
    for t in range(lo, hi + 1):
        pos[seq[t]] = t
    # the chains reach w + 1 positions beyond lo..hi and every chain holds ≥ 2w + 3 nodes,
    # so the longer chain's length + 2 bounds the reach safely
    reach = max(c, c2) + 2
    if (hi - lo) + 2 * reach + 1 >= k:
        for t in range(k):
            x = seq[t]
            y = seq[(t + 1) % k]
            ec[t] = _cost(x, st[x], y, st[y], states, nb, table, geo, cache, pool)
    else:
        for tt in range(lo - reach, hi + reach + 1):
            t = tt % k
            x = seq[t]
            y = seq[(t + 1) % k]
            ec[t] = _cost(x, st[x], y, st[y], states, nb, table, geo, cache, pool)


@njit(cache=True)
def local_search(seq, st, states, flip, cand, nb, table, geo, w, max_passes, cache, pool, cnt):
    """2-opt and Or-opt with chain-DP scoring until no improving move (in place).
    Returns the number of moves applied."""
    k = seq.shape[0]
    m, S, _ = states.shape
    K = cand.shape[1]
    if k < 2 * w + 5:
        return 0
    pos = np.empty(m, np.int64)
    nodes = np.empty(2 * k + 2 * w + 8, np.int64)
    fixed = np.empty(2 * k + 2 * w + 8, np.int64)
    free = np.zeros(2 * k + 2 * w + 8, np.bool_)
    out = np.empty(2 * k + 2 * w + 8, np.int64)
    nodes2 = np.empty(2 * w + 8, np.int64)
    fixed2 = np.empty(2 * w + 8, np.int64)
    free2 = np.zeros(2 * w + 8, np.bool_)
    out2 = np.empty(2 * w + 8, np.int64)
    ec = np.empty(k)
    moves = 0
    eps = 1e-9 * max(1.0, geo[0])
    for _pass in range(max_passes):
        improved = False
        for t in range(k):
            pos[seq[t]] = t
        for t in range(k):
            a = seq[t]
            b = seq[(t + 1) % k]
            ec[t] = _cost(a, st[a], b, st[b], states, nb, table, geo, cache, pool)
        # ------------------------------------------------------------- 2-opt
        for i in range(1, k - 1):
            a = seq[i - 1]
            for kk in range(K):
                j = pos[cand[a, kk]]
                if j <= i or j > k - 1:
                    continue
                L = (j - i + 1) + 2 * (w + 1)   # w+1 before, the segment, w+1 after
                if L > k:
                    continue
                if j - i >= 2 * w + 1:
                    # long reversal: its inner legs keep their lengths (flipped states), so
                    # score the two ends as separate chains, O(w) instead of O(j - i)
                    c = 0
                    for p in range(i - 1 - w, i):
                        nd = seq[p % k]
                        nodes[c] = nd
                        fixed[c] = st[nd]
                        c += 1
                    for p in range(j, j - w - 1, -1):
                        nd = seq[p]
                        nodes[c] = nd
                        fixed[c] = flip[st[nd]]
                        c += 1
                    c2 = 0
                    for p in range(i + w, i - 1, -1):
                        nd = seq[p]
                        nodes2[c2] = nd
                        fixed2[c2] = flip[st[nd]]
                        c2 += 1
                    for p in range(j + 1, j + 2 + w):
                        nd = seq[p % k]
                        nodes2[c2] = nd
                        fixed2[c2] = st[nd]
                        c2 += 1
                    for t in range(c):
                        free[t] = False
                        free2[t] = False
                    _mark_free(free, c, w, w)
                    _mark_free(free, c, w + 1, w)
                    _mark_free(free2, c2, w, w)
                    _mark_free(free2, c2, w + 1, w)
                    for t in range(c):
                        if free[t]:
                            fixed[t] = -1
                        if free2[t]:
                            fixed2[t] = -1
                    old = 0.0
                    for p in range(i - 1 - w, i):
                        old += ec[p % k]
                    for p in range(j - w, j):
                        old += ec[p]
                    for p in range(i, i + w):
                        old += ec[p]
                    for p in range(j, j + w + 1):
                        old += ec[p % k]
                    new = _chain_dp(nodes, fixed, c, states, nb, table, geo, out, cache, pool, cnt)
                    if new >= old - eps:
                        continue
                    new += _chain_dp(nodes2, fixed2, c2, states, nb, table, geo, out2, cache,
                                     pool, cnt)
                    if new < old - eps:
                        for p in range(i, j + 1):
                            nd = seq[p]
                            st[nd] = flip[st[nd]]
                        lo = i
                        hi = j
                        while lo < hi:
                            tmp = seq[lo]
                            seq[lo] = seq[hi]
                            seq[hi] = tmp
                            lo += 1
                            hi -= 1
                        for t in range(c):
                            st[nodes[t]] = out[t]
                        for t in range(c2):
                            st[nodes2[t]] = out2[t]
                        for t in range(k):
                            pos[seq[t]] = t
                        for t in range(k):
                            x = seq[t]
                            y = seq[(t + 1) % k]
                            ec[t] = _cost(x, st[x], y, st[y], states, nb, table, geo, cache, pool)
                        moves += 1
                        improved = True
                        a = seq[i - 1]
                    continue
                # chain: old positions i-1-w .. i-1, then j..i reversed, then j+1 .. j+1+w
                c = 0
                for p in range(i - 1 - w, i):
                    nd = seq[p % k]
                    nodes[c] = nd
                    fixed[c] = st[nd]
                    c += 1
                for p in range(j, i - 1, -1):
                    nd = seq[p]
                    nodes[c] = nd
                    fixed[c] = flip[st[nd]]
                    c += 1
                for p in range(j + 1, j + 2 + w):
                    nd = seq[p % k]
                    nodes[c] = nd
                    fixed[c] = st[nd]
                    c += 1
                for t in range(L):
                    free[t] = False
                e1 = w          # element seq[i-1]; changed legs (e1, e1+1) and (e2, e2+1)
                e2 = w + (j - i) + 1
                _mark_free(free, L, e1, w)
                _mark_free(free, L, e1 + 1, w)
                _mark_free(free, L, e2, w)
                _mark_free(free, L, e2 + 1, w)
                for t in range(L):
                    if free[t]:
                        fixed[t] = -1
                old = 0.0
                for p in range(i - 1 - w, j + 1 + w):
                    old += ec[p % k]
                new = _chain_dp(nodes, fixed, L, states, nb, table, geo, out, cache, pool, cnt)
                if new < old - eps:
                    # apply: reverse, then take the chain's states
                    lo = i
                    hi = j
                    while lo < hi:
                        tmp = seq[lo]
                        seq[lo] = seq[hi]
                        seq[hi] = tmp
                        lo += 1
                        hi -= 1
                    for t in range(L):
                        st[nodes[t]] = out[t]
                    for t in range(k):
                        pos[seq[t]] = t
                    for t in range(k):
                        x = seq[t]
                        y = seq[(t + 1) % k]
                        ec[t] = _cost(x, st[x], y, st[y], states, nb, table, geo, cache, pool)
                    moves += 1
                    improved = True
                    a = seq[i - 1]
        # ------------------------------------------------------------- Or-opt (one node)
        for v0 in range(1, k):
            v = seq[v0]
            p = pos[v]
            if p == 0:
                continue
            for kk in range(2 * K):
                u = cand[v, kk // 2]
                cpos = pos[u] if kk % 2 == 0 else pos[u] - 1   # insert after position cpos
                if cpos < 0:
                    cpos += k
                if cpos == p or cpos == p - 1:
                    continue
                far = (cpos > p and cpos - p >= 2 * w + 2) or (cpos < p and p - cpos >= 2 * w + 3)
                if far:
                    # removal and insertion far apart: two independent chains, O(w) each
                    span = (cpos - p) + 2 * w + 3 if cpos > p else p - cpos + 2 * w + 2
                    if span > k:
                        continue
                    c = 0
                    for q in range(p - 1 - w, p):
                        nd = seq[q % k]
                        nodes[c] = nd
                        fixed[c] = st[nd]
                        c += 1
                    for q in range(p + 1, p + 2 + w):
                        nd = seq[q % k]
                        nodes[c] = nd
                        fixed[c] = st[nd]
                        c += 1
                    c2 = 0
                    for q in range(cpos - w, cpos + 1):
                        nd = seq[q % k]
                        nodes2[c2] = nd
                        fixed2[c2] = st[nd]
                        c2 += 1
                    nodes2[c2] = v
                    fixed2[c2] = st[v]
                    c2 += 1
                    for q in range(cpos + 1, cpos + 2 + w):
                        nd = seq[q % k]
                        nodes2[c2] = nd
                        fixed2[c2] = st[nd]
                        c2 += 1
                    for t in range(c):
                        free[t] = False
                    for t in range(c2):
                        free2[t] = False
                    _mark_free(free, c, w, w)
                    _mark_free(free, c, w + 1, w)
                    _mark_free(free2, c2, w, w)
                    _mark_free(free2, c2, w + 1, w)
                    _mark_free(free2, c2, w + 2, w)
                    for t in range(c):
                        if free[t]:
                            fixed[t] = -1
                    for t in range(c2):
                        if free2[t]:
                            fixed2[t] = -1
                    old = 0.0
                    for q in range(p - 1 - w, p + w + 1):
                        old += ec[q % k]
                    for q in range(cpos - w, cpos + w + 1):
                        old += ec[q % k]
                    new = _chain_dp(nodes, fixed, c, states, nb, table, geo, out, cache, pool, cnt)
                    if new >= old - eps:
                        continue
                    new += _chain_dp(nodes2, fixed2, c2, states, nb, table, geo, out2, cache,
                                     pool, cnt)
                    if new < old - eps:
                        _apply_relocation(seq, st, pos, ec, p, cpos, v, nodes, out, c,
                                          nodes2, out2, c2, states, nb, table, geo, cache, pool)
                        moves += 1
                        improved = True
                        break
                    continue
                if cpos > p:
                    L = (cpos - p) + 2 * w + 3
                    if L > k:
                        continue
                    c = 0
                    for q in range(p - 1 - w, p):
                        nd = seq[q % k]
                        nodes[c] = nd
                        fixed[c] = st[nd]
                        c += 1
                    for q in range(p + 1, cpos + 1):
                        nd = seq[q]
                        nodes[c] = nd
                        fixed[c] = st[nd]
                        c += 1
                    ev = c
                    nodes[c] = v
                    fixed[c] = st[v]
                    c += 1
                    for q in range(cpos + 1, cpos + 2 + w):
                        nd = seq[q % k]
                        nodes[c] = nd
                        fixed[c] = st[nd]
                        c += 1
                    L = c
                    for t in range(L):
                        free[t] = False
                    _mark_free(free, L, w, w)          # seq[p-1]
                    _mark_free(free, L, w + 1, w)      # seq[p+1]
                    _mark_free(free, L, ev - 1, w)
                    _mark_free(free, L, ev, w)
                    _mark_free(free, L, ev + 1, w)
                    old = 0.0
                    for q in range(p - 1 - w, cpos + 1 + w):
                        old += ec[q % k]
                else:
                    # cpos < p - 1: chain old positions cpos-w .. p+1+w
                    if p - cpos + 2 * w + 2 > k:
                        continue
                    c = 0
                    for q in range(cpos - w, cpos + 1):
                        nd = seq[q % k]
                        nodes[c] = nd
                        fixed[c] = st[nd]
                        c += 1
                    ev = c
                    nodes[c] = v
                    fixed[c] = st[v]
                    c += 1
                    for q in range(cpos + 1, p):
                        nd = seq[q % k]
                        nodes[c] = nd
                        fixed[c] = st[nd]
                        c += 1
                    er = c - 1
                    for q in range(p + 1, p + 2 + w):
                        nd = seq[q % k]
                        nodes[c] = nd
                        fixed[c] = st[nd]
                        c += 1
                    L = c
                    if L > k:
                        continue
                    for t in range(L):
                        free[t] = False
                    _mark_free(free, L, ev - 1, w)
                    _mark_free(free, L, ev, w)
                    _mark_free(free, L, ev + 1, w)
                    _mark_free(free, L, er, w)
                    _mark_free(free, L, er + 1, w)
                    old = 0.0
                    for q in range(cpos - w, p + 1 + w):
                        old += ec[q % k]
                for t in range(L):
                    if free[t]:
                        fixed[t] = -1
                new = _chain_dp(nodes, fixed, L, states, nb, table, geo, out, cache, pool, cnt)
                if new < old - eps:
                    # one chain only: the second is empty (length 0)
                    _apply_relocation(seq, st, pos, ec, p, cpos, v, nodes, out, L,
                                      nodes2, out2, 0, states, nb, table, geo, cache, pool)
                    moves += 1
                    improved = True
                    break
        if not improved:
            break
    return moves


def new_cache(n_slots: int, S: int):
    """An empty leg-matrix cache (typed dict pair -> slot) with ``n_slots`` (S, S) slots."""
    from numba import types
    from numba.typed import Dict

    cache = Dict.empty(key_type=types.int64, value_type=types.int64)
    return cache, np.empty((max(0, int(n_slots)), S, S)), np.zeros(1, np.int64)
