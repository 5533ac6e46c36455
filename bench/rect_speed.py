"""CPU time of the rectangle generator on its two slow user cases, in this process:

    python bench/rect_speed.py [kat|small] ...

kat: Katoomba (examples/katoomba-700x900.geojson), phantom-4-rtk, 60 m; small: the tests'
160 × 110 m box at the altitude of a 1.5 cm GSD. Each case: the first call (with its imports:
numba's cache load, and whatever else the generator pulls in) and a second, warm one; process
time (user + sys), so the load of a shared machine inflates it less than wall time.
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))


def main(argv=None) -> int:
    t00 = time.process_time()
    import plan_survey
    from plan_survey.io.geojson_in import load_terrain
    from plan_survey.mission.vantage.rect_lattice import rect_lattice_vantage_set
    from plan_survey.models import Limits, catalogue_camera
    cam = catalogue_camera("phantom-4-rtk")
    for case in (argv or sys.argv[1:] or ["kat", "small"]):
        if case == "kat":
            terrain = load_terrain(str(REPO / "examples/katoomba-700x900.geojson"))
            lim = Limits(altitude_m=60.0)
        else:
            from terrain_files import box_m, collection, feature, polygon, write
            path = write(Path(tempfile.mkdtemp()),
                         collection(feature(polygon(box_m(0, 0, 160, 110)))))
            terrain = load_terrain(str(path))
            lim = Limits(altitude_m=cam.height_for_gsd_m(1.5))
        t0 = time.process_time()
        vs = rect_lattice_vantage_set(terrain, cam, lim)
        t1 = time.process_time()
        rect_lattice_vantage_set(terrain, cam, lim)
        t2 = time.process_time()
        print(f"{case}: {Path(plan_survey.__file__).parents[1]} n={len(vs)} yaw "
              f"{vs.notes['yaw_deg']:.2f}: first call {t1 - t0:.2f} s CPU, second "
              f"{t2 - t1:.2f} s CPU, process so far {t2 - t00:.2f} s CPU", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
