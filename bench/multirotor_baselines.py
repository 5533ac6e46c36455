"""Baselines the thesis compares the SOM-Bézier planner with (Tables 5.2–5.3), for bench/.

* TOS — time-optimal strategy: Euclidean TSP order, straight legs, stop at every point
  (``plan_survey.mission.tours.multirotor.som.plan_tos``).
* 3DAA — 3-D alternating algorithm (after Savla–Frazzoli–Bullo, in the Bézier setting):
  Euclidean TSP order through the vantage points themselves, every other edge flown
  straight (both end headings along the edge), the remaining edges joined by cubic
  Bézier curves between the fixed headings (tangent lengths a third of the chord); time
  from the same velocity profile.
* EA — evolutionary algorithm over visiting order, headings and tangent-length scales:
  random initial orders, tournament selection, order crossover, inversion/swap and
  Gaussian mutations, elitism; waypoints seated at the alternate locations of each
  order inside the δ-balls (the same ``ball_fraction``·δ as the product's SOM, 0.75 δ, so
  both solve one problem, and like it with z-monotone curves unless ``z_monotone=False``);
  fitness = travel time of the G1 Bézier chain (same profile).
"""
from __future__ import annotations

import time

import numpy as np

from plan_survey.mission.tours.multirotor import som as K  # its public kernels
from plan_survey.mission.tours.multirotor.bezier import control_points, headings_from_angles
from plan_survey.mission.tours.multirotor.som import (DEFAULT_BALL_FRACTION, initial_chain, build_tour,
                                     etsp_order)
from plan_survey.mission.types import PlannerStatus
from plan_survey.mission.tours.multirotor.velocity import kinematic_limits


def _unit(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-12)


def plan_3daa(points_m, home_m, vehicle, limits, *, seed=0):
    pts = np.asarray(points_m, float).reshape(-1, 3)
    home = np.asarray(home_m, float)
    nodes = np.vstack([home, pts])
    order = etsp_order(nodes)
    W = nodes[order]
    n = len(W)
    edge = _unit(np.roll(W, -1, axis=0) - W)          # edge i: W_i -> W_{i+1}
    straight = np.zeros(n, bool)
    straight[0:n - (n % 2):2] = True                   # edges 0, 2, 4, … (not n-1 if n odd)
    H = np.empty((n, 3))
    for i in range(n):
        if straight[i]:
            H[i] = edge[i]
        elif straight[(i - 1) % n]:
            H[i] = edge[(i - 1) % n]
        else:
            H[i] = _unit(edge[i] + edge[(i - 1) % n])
    chord = np.linalg.norm(np.roll(W, -1, axis=0) - W, axis=1)
    la = np.maximum(chord / 3.0, 1e-3)
    lb = np.maximum(np.roll(chord, 1) / 3.0, 1e-3)
    ctrl = control_points(W, H, la, lb)
    order_t = np.concatenate([[-1], order[1:] - 1])
    return build_tour(ctrl, order_t, pts, limits.delta_m, vehicle, planner="3daa",
                      status=PlannerStatus.EXACT)


def plan_ea(points_m, home_m, vehicle, limits, *, seed=0, population=40, generations=300,
            time_budget_s=None, samples=16, ball_fraction=DEFAULT_BALL_FRACTION,
            z_monotone=True):
    pts = np.asarray(points_m, float).reshape(-1, 3)
    home = np.asarray(home_m, float)
    targets = np.vstack([home, pts])
    n = len(targets)
    # the same problem as the product's SOM: waypoints within ball_fraction·δ (tracking margin)
    radii = np.concatenate([[0.0], np.full(n - 1, ball_fraction * limits.delta_m)])
    lim = np.asarray(kinematic_limits(vehicle), float)
    tgrid = 0.5 * (1.0 - np.cos(np.pi * np.linspace(0.0, 1.0, samples + 1)))
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()

    def decode(ind):
        perm, dth, dps, sc = ind
        order = np.concatenate([[0], perm])
        P = targets[order]
        R = radii[order]
        W = K.seat_waypoints(P, R, P.copy(), 3)
        th, ps, la, lb = initial_chain(W)
        th = th + dth[order]
        ps = np.clip(ps + dps[order], -1.4, 1.4)
        f = sc[order]
        la, lb = la * f * 4 / 3, lb * f * 4 / 3               # f = 1 ⇒ a third of the chord
        if z_monotone:                # the product's rule: no curve overshoots its end altitudes
            K.clamp_headings_z(W, th, ps, la, lb)
        H = headings_from_angles(th, ps)
        return order, W, H, la, lb

    def fitness(ind):
        _, W, H, la, lb = decode(ind)
        t, _ = K.chain_time(W, H, la, lb, tgrid, lim)
        return t

    def random_ind():
        return (rng.permutation(np.arange(1, n)), rng.normal(0, 0.2, n), rng.normal(0, 0.1, n),
                rng.uniform(0.3, 1.0, n))

    def ox(a, b):
        m = len(a)
        if m < 3:
            return a.copy()
        i, j = sorted(rng.choice(m, 2, replace=False))
        child = -np.ones(m, int)
        child[i:j] = a[i:j]
        fill = [x for x in b if x not in set(a[i:j])]
        child[child < 0] = fill
        return child

    def mutate(ind):
        perm, dth, dps, sc = (x.copy() for x in ind)
        m = len(perm)
        if m >= 2 and rng.random() < 0.5:
            i, j = sorted(rng.choice(m, 2, replace=False))
            perm[i:j + 1] = perm[i:j + 1][::-1]
        if m >= 2 and rng.random() < 0.2:
            i, j = rng.choice(m, 2, replace=False)
            perm[i], perm[j] = perm[j], perm[i]
        k = rng.random(n) < 2.0 / n
        dth[k] += rng.normal(0, 0.3, k.sum())
        dps[k] += rng.normal(0, 0.1, k.sum())
        sc[k] = np.clip(sc[k] * np.exp(rng.normal(0, 0.3, k.sum())), 0.05, 1.5)
        return perm, dth, dps, sc

    pop = [random_ind() for _ in range(population)]
    fit = [fitness(p) for p in pop]
    for g in range(generations):
        if time_budget_s is not None and time.perf_counter() - t0 > time_budget_s:
            break
        elite = int(np.argmin(fit))
        new, nf = [pop[elite]], [fit[elite]]
        while len(new) < population:
            a = min(rng.choice(population, 3, replace=False), key=lambda i: fit[i])
            b = min(rng.choice(population, 3, replace=False), key=lambda i: fit[i])
            pa, pb = pop[a], pop[b]
            child = (ox(pa[0], pb[0]),) + tuple(np.where(rng.random(n) < 0.5, x, y)
                                                 for x, y in zip(pa[1:], pb[1:]))
            child = mutate(child)
            new.append(child)
            nf.append(fitness(child))
        pop, fit = new, nf
    best = pop[int(np.argmin(fit))]
    order, W, H, la, lb = decode(best)
    ctrl = control_points(W, H, la, lb)
    order_t = np.concatenate([[-1], order[1:] - 1])
    return build_tour(ctrl, order_t, pts, limits.delta_m, vehicle, planner="ea",
                      status=PlannerStatus.EXACT,
                      notes={"generations": g + 1 if generations else 0})
