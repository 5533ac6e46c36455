"""Baselines of the thesis's Table 5.1 for Dubins tours: a genetic algorithm (GA, as in
[257]) and the Grey Wolf Optimizer (GWO, [258]), both searching the visiting order with the
headings given by the alternating rule (every other leg straight), fitness = Dubins length.

GA: permutation encoding, tournament selection (3), order crossover (OX), swap + inversion
mutation, 2 elites. GWO: random-key encoding (order = argsort of a wolf's position in
[0, 1]^n), the α/β/δ update with a decreasing linearly from 2 to 0. Both seeded.
They return plan_survey.mission.tours.fixedwing.dtsp.DTSPNResult like the cycle planners.
"""
from __future__ import annotations

import numpy as np

from plan_survey.mission.tours.fixedwing.planners import alternating_cycle


def _fitness(order, c, rho, anchor_pose):
    return alternating_cycle(c, None, rho, anchor_pose=anchor_pose, order=order)


def _nodes(c, anchor_pose):
    n = len(c)
    free = list(range(n))
    fixed = [n] if anchor_pose is not None else [free.pop(0)] if n else []
    return free, fixed


def ga_cycle(centres_m, radii_m, rho_m, *, anchor_pose=None, seed=0, pop=40,
             generations=None, p_mut=0.3):
    c = np.asarray(centres_m, float).reshape(-1, 2)
    rng = np.random.default_rng(seed)
    free, fixed = _nodes(c, anchor_pose)
    k = len(free)
    if k < 3:
        return _fitness(fixed + free, c, rho_m, anchor_pose)
    gens = generations if generations is not None else int(min(150, 20 + 2 * k))
    # seed half the population with the ETSP order (as GA implementations for DTSP do)
    start = alternating_cycle(c, None, rho_m, anchor_pose=anchor_pose).seq[1:]
    P = [np.array(start)] + [rng.permutation(free) for _ in range(pop - 1)]
    f = np.array([_fitness(fixed + list(p), c, rho_m, anchor_pose).length_m for p in P])
    for _ in range(gens):
        elite = np.argsort(f)[:2]
        newP = [P[i] for i in elite]
        while len(newP) < pop:
            a = min(rng.choice(pop, 3, replace=False), key=lambda i: f[i])
            b = min(rng.choice(pop, 3, replace=False), key=lambda i: f[i])
            i, j = sorted(rng.choice(k, 2, replace=False))
            child = -np.ones(k, int)
            child[i:j + 1] = P[a][i:j + 1]
            rest = [g for g in P[b] if g not in set(child[i:j + 1])]
            child[child < 0] = rest
            if rng.random() < p_mut:
                x, y = rng.choice(k, 2, replace=False)
                child[x], child[y] = child[y], child[x]
            if rng.random() < p_mut:
                x, y = sorted(rng.choice(k, 2, replace=False))
                child[x:y + 1] = child[x:y + 1][::-1]
            newP.append(child)
        P = newP
        f = np.array([_fitness(fixed + list(p), c, rho_m, anchor_pose).length_m for p in P])
    best = P[int(np.argmin(f))]
    return _fitness(fixed + list(best), c, rho_m, anchor_pose)


def gwo_cycle(centres_m, radii_m, rho_m, *, anchor_pose=None, seed=0, wolves=20,
              iterations=None):
    c = np.asarray(centres_m, float).reshape(-1, 2)
    rng = np.random.default_rng(seed)
    free, fixed = _nodes(c, anchor_pose)
    k = len(free)
    if k < 3:
        return _fitness(fixed + free, c, rho_m, anchor_pose)
    its = iterations if iterations is not None else int(min(100, 20 + 2 * k))
    free_a = np.array(free)
    X = rng.random((wolves, k))

    def fit(x):
        return _fitness(fixed + list(free_a[np.argsort(x)]), c, rho_m, anchor_pose).length_m

    f = np.array([fit(x) for x in X])
    for t in range(its):
        a = 2.0 * (1 - t / its)
        lead = X[np.argsort(f)[:3]]
        new = np.empty_like(X)
        for w in range(wolves):
            parts = []
            for L in lead:
                A = 2 * a * rng.random(k) - a
                C = 2 * rng.random(k)
                parts.append(L - A * np.abs(C * L - X[w]))
            new[w] = np.clip(np.mean(parts, axis=0), 0.0, 1.0)
        X = new
        f = np.array([fit(x) for x in X])
    best = X[int(np.argmin(f))]
    return _fitness(fixed + list(free_a[np.argsort(best)]), c, rho_m, anchor_pose)
