"""δ-robust line of sight (issue 14 item 5): what it costs and what it buys.

One command: ``python bench/delta_robust.py``. For obstacle scenes, the occlusion-aware
vantage set (``colouring_vantage_set``) certified at the vantage points (``robust=False``,
the old certificate) and δ-robustly (the default), in the same run: vantage count, planning
time and their ratio, and the coverage the photos would certify if each were taken δ from its
point (every point displaced by δ in a random 3-D direction, 5 draws; the point certificate
at the displaced positions: the minimum over the draws).
"""
from __future__ import annotations

import os
import platform
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))

from dataclasses import replace  # noqa: E402

from plan_survey.io.geojson_in import load_terrain  # noqa: E402
from plan_survey.mission.coverage.los import certify_los  # noqa: E402
from plan_survey.mission.vantage.colouring import colouring_vantage_set  # noqa: E402
from plan_survey.models import Camera, Limits  # noqa: E402

SCENES = [("thesis 20x20 (res 0.25 m)", "thesis-occlusion-20x20.geojson", 0.25),
          ("urban block 240x180 (res 2 m)", "urban-block.geojson", 2.0)]


def displaced_min(vs, terrain, cam, delta, res, draws=5):
    rng = np.random.default_rng(0)
    worst = 1.0
    for _ in range(draws):
        u = rng.normal(size=(len(vs), 3))
        u *= delta / np.linalg.norm(u, axis=1, keepdims=True)
        moved = replace(vs, xy_m=vs.xy_m + u[:, :2], alt_m=vs.alt_m + u[:, 2])
        worst = min(worst, certify_los(moved, terrain, cam, resolution_m=res).fraction_seen)
    return worst


def main():
    cam, limits = Camera(fov_deg=60), Limits()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"Python {platform.python_version()}")
    print("| scene | points (at the points) | points (δ-robust) | time ratio robust/points "
          "| displaced-photo coverage, at the points | displaced, δ-robust |")
    print("|---|---|---|---|---|---|")
    for name, file, res in SCENES:
        t = load_terrain(os.path.join(HERE, "..", "examples", file))
        row = {}
        for robust in (False, True):
            t0 = time.perf_counter()
            vs = colouring_vantage_set(t, cam, limits, resolution_m=res, robust=robust)
            dt = time.perf_counter() - t0
            cert = vs.notes["certificate"]
            r = cert.resolution_m
            row[robust] = (len(vs), dt, cert.fraction_seen,
                           displaced_min(vs, t, cam, limits.delta_m, r))
        (n0, t0_, c0, d0), (n1, t1, c1, d1) = row[False], row[True]
        print(f"| {name} | {n0} (cert {c0:.4f}, {t0_:.1f} s) | {n1} (cert {c1:.4f}, "
              f"{t1:.1f} s) | {t1 / t0_:.2f} | {d0:.5f} | {d1:.5f} |", flush=True)


if __name__ == "__main__":
    main()
