"""Rectangle footprints with line of sight against the inscribed cone, same run.

    python bench/camera_los.py

For examples/urban-block.geojson (12 buildings) and examples/mountain-jacksboro.geojson on
examples/jacksboro-dem.tif, each catalogue camera below, default ``Limits()`` (20–120 m
AGL, certificate at the vantage points): the vantage count and CPU time (user + sys) of the
cone plan (``pipeline.certified_vantage_set``, the cone inscribed in the footprint) and of
the rectangle plan (``pipeline.certified_rect_vantage_set``: the camera's pyramid in the
line-of-sight certificate), both certified by the raster line-of-sight certificate.
"""
from __future__ import annotations

import platform
import resource
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from plan_survey.io.terrain_in import load_terrain  # noqa: E402
from plan_survey.models import Limits, Multirotor, catalogue_camera  # noqa: E402
from plan_survey.pipeline import certified_rect_vantage_set, certified_vantage_set  # noqa: E402

CAMERAS = ("phantom-4-rtk", "zenmuse-p1-35mm")


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def main() -> int:
    ex = ROOT / "examples"
    cases = [("urban-block", load_terrain(str(ex / "urban-block.geojson"))),
             ("mountain-jacksboro", load_terrain(str(ex / "mountain-jacksboro.geojson"),
                                                 dem_path=str(ex / "jacksboro-dem.tif")))]
    print(f"# bench/camera_los.py ({platform.machine()}, Python {platform.python_version()}, "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())})")
    print("| scene | camera | cone n | cone cert | cone cpu s | rect n | rect cert | rect yaw | "
          "rect cpu s | rect/cone |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, terrain in cases:
        for cam_name in CAMERAS:
            cam = catalogue_camera(cam_name)
            t0 = _cpu_s()
            vc, cc = certified_vantage_set(terrain, cam, Limits())
            t1 = _cpu_s()
            vr, cr = certified_rect_vantage_set(terrain, cam, Limits(), vehicle=Multirotor())
            t2 = _cpu_s()
            print(f"| {name} | {cam_name} | {len(vc)} | {cc.fraction_seen:.6f} {cc.method} | "
                  f"{t1 - t0:.1f} | {len(vr)} | {cr.fraction_seen:.6f} {cr.method} | "
                  f"{float(vr.yaw_deg[0]):.1f}° | {t2 - t1:.1f} | {len(vr) / len(vc):.3f} |",
                  flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
