"""Deterministic ETSP search (count budget) against fast-tsp's wall-clock search (issue 12).

    python bench/etsp_determinism.py

Uniform random points in a 1 km square (numpy seed 1); fast-tsp as the planners called it
before (duration min(3, 0.05 + 0.002 n) s, stop_when_converged, one thread), run twice to
show whether it repeats; then ``etsp.solve_etsp`` (exact to 16 nodes, else 2-opt/Or-opt
ILS with ``default_kicks(n)`` kicks), twice.
"""
from __future__ import annotations

import time

import fast_tsp
import numpy as np

from plan_survey.mission.tours.etsp import default_kicks, solve_etsp, tour_length_m


def main() -> None:
    rng = np.random.default_rng(1)
    solve_etsp(rng.random((30, 2)))  # numba compile/cache load outside the timing
    print("| n | fast-tsp length m | same twice | s | ILS kicks | ILS length m | same twice | s | ratio |")
    print("|---|---|---|---|---|---|---|---|---|")
    for n in (20, 50, 100, 300, 1000):
        p = rng.random((n, 2)) * 1000.0
        d = np.linalg.norm(p[:, None] - p[None], axis=-1)
        di = np.rint(d * 65000 / d.max()).astype(np.int64).tolist()
        t = time.perf_counter()
        f = [fast_tsp.find_tour(di, duration_seconds=min(3.0, 0.05 + 0.002 * n),
                                max_threads=1, stop_when_converged=True) for _ in range(2)]
        tf = (time.perf_counter() - t) / 2
        t = time.perf_counter()
        o = [solve_etsp(p) for _ in range(2)]
        to = (time.perf_counter() - t) / 2
        lf, lo = tour_length_m(p, f[0]), tour_length_m(p, o[0])
        print(f"| {n} | {lf:,.0f} | {f[0] == f[1]} | {tf:.3f} | {default_kicks(n)} | "
              f"{lo:,.0f} | {o[0] == o[1]} | {to:.3f} | {lo / lf:.4f} |")


if __name__ == "__main__":
    main()
