"""Written files are safe for a loader that sends every line of a .waypoints file (MAVProxy's
``wp load``) to either flavour, and no ground altitude is invented (issue 12, item 13)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavwp
from simhelpers import RawGCS, sim_world

from plan_survey import Camera, load_terrain, plan_survey, write_plan
from plan_survey.cli import main
from plan_survey.mavlink.defs import M
from plan_survey.mavlink import enums as mav

REPO = Path(__file__).resolve().parents[1]
TERRAIN = REPO / "examples" / "holed-area.geojson"
RELATIVE = (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan")
    plan = plan_survey(load_terrain(TERRAIN), camera=Camera(fov_deg=90))
    write_plan(plan, out)
    return plan, out


def _send_every_line(port: int, path: Path):
    """MAVProxy-style upload: every line of the file, line 0 included, as MISSION_ITEM_INT."""
    loader = mavwp.MAVWPLoader()
    n = loader.load(str(path))
    gcs = RawGCS(port)
    try:
        gcs.send(M.MAVLink_mission_count_message(1, 1, n, 0))
        while True:
            m = gcs.recv(lambda m: m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST",
                                                    "MISSION_ACK"), timeout=5.0)
            assert m is not None, "vehicle went silent"
            if m.get_type() == "MISSION_ACK":
                return m.type, loader
            w = loader.wp(m.seq)
            gcs.send(M.MAVLink_mission_item_int_message(
                1, 1, m.seq, w.frame, w.command, 0, w.autocontinue, w.param1, w.param2,
                w.param3, w.param4, int(round(w.x * 1e7)), int(round(w.y * 1e7)), w.z, 0))
    finally:
        gcs.close()


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_sending_every_line_never_goes_below_the_survey_band(written, flavour):
    plan, out = written
    floor_m = float(min(plan.vantage.alt_m))
    with sim_world(flavour=flavour) as w:
        result, loader = _send_every_line(w.ports[0], out / "uav-1.waypoints")
        assert result == M.MAV_MISSION_ACCEPTED
        stored = list(w.vehicles[0].server.mission)
    assert loader.count() == len(plan.missions[0].items) + 1
    positioned = [loader.wp(k) for k in range(loader.count())
                  if loader.wp(k).command in (mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_TAKEOFF)]
    for wp in positioned:  # relative to home, never under the survey band, never 0 m AMSL
        assert wp.frame in RELATIVE, (wp.seq, wp.frame)
        assert wp.z >= floor_m - 1e-6, (wp.seq, wp.z)
    home_line = loader.wp(0)
    m0 = plan.missions[0]
    assert (home_line.x, home_line.y) == (pytest.approx(m0.home_lat_deg),
                                          pytest.approx(m0.home_lon_deg))
    if flavour == "px4":  # PX4 keeps line 0 as a real first waypoint: over home, harmless
        assert len(stored) == loader.count()
        for it in stored:
            if it.command in (mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_TAKEOFF):
                assert it.frame in RELATIVE and it.z >= floor_m - 1e-3


def test_no_dem_no_invented_ground_altitude(written):
    plan, out = written
    doc = json.loads((out / "uav-1.plan").read_text())
    assert doc["planSurvey"]["homeAltitudeKnown"] is False
    assert doc["mission"]["plannedHomePosition"][2] == 0.0  # QGC needs a number: placeholder
    # inspect says it does not know the home altitude of the .waypoints file
    from plan_survey.io.inspect import mission_stats, read_mission_file
    stats = mission_stats(read_mission_file(out / "uav-1.waypoints"))
    assert stats["home"] is None or not (stats["home"]["alt_amsl_m"] == 0.0)


def test_dem_home_altitude_is_the_dem_ground(tmp_path):
    terrain = load_terrain(REPO / "examples" / "mountain-jacksboro.geojson",
                           dem_path=REPO / "examples" / "jacksboro-dem.tif")
    from plan_survey.mission.items import build_mission
    from plan_survey.mission.types import PlannerStatus, Tour
    from plan_survey.models import Limits, Multirotor
    tour = Tour(path_m=np.zeros((2, 3)), waypoints=[], order=[], length_m=0.0, time_s=0.0,
                planner="t", status=PlannerStatus.EXACT)
    m = build_mission(tour, terrain, Multirotor(), Limits(), alt_frame="relative")
    assert m.home_amsl_known and m.home_amsl_m == pytest.approx(terrain.home_ground_amsl_m)
    assert m.home_amsl_m > 100.0  # the Tennessee ridge, not sea level


@pytest.mark.parametrize("argv,words", [
    (["--alt-frame", "terrain"], ["PX4", "--flavour ardupilot"]),
    (["--alt-frame", "terrain", "--flavour", "px4", "--simulate"], ["UNSUPPORTED_FRAME"]),
    (["--alt-frame", "amsl"], ["--dem"]),
])
def test_frames_an_autopilot_would_misread_are_refused(tmp_path, capsys, argv, words):
    code = main([str(TERRAIN), "--out", str(tmp_path / "o"), *argv])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "--alt-frame" in err and all(w in err for w in words)
    assert not (tmp_path / "o").exists()
