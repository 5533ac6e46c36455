"""The autopilot's mission capacity is respected (issue 16, item 4): a mission over it is
refused with a clear message, never silently truncated — at plan time with --flavour or
--mission-capacity (exit 2, nothing written), at upload when the vehicle answers
MAV_MISSION_NO_SPACE (exit 4, the vehicle's stored mission unchanged). The simulator's
capacity is set with ``plan-survey sim --max-items``.

Oracles: the item counts in report.json and the .plan files; the vehicle's own store."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from plan_survey.cli import main
from plan_survey.mavlink import enums
from plan_survey.mavlink.link import connect
from plan_survey.sim.cli import _add_arguments, build_world, run_sim
from simhelpers import LAT0, LON0, make_mission, make_terrain
from terrain_files import small_area_file


def _area(tmp: Path) -> Path:
    return small_area_file(tmp)


ARGS = ["--uavs", "2", "--altitude", "30", "--quiet"]


@pytest.fixture(scope="module")
def counts(tmp_path_factory) -> tuple[Path, list[int]]:
    """The terrain and each UAV's item count, from a plan without a capacity check."""
    tmp = tmp_path_factory.mktemp("cap")
    terrain = _area(tmp)
    assert main([str(terrain), "--out", str(tmp / "o"), *ARGS]) == 0
    report = json.loads((tmp / "o" / "report.json").read_text())
    n = [u["item_count"] for u in report["uavs"]]
    for u in report["uavs"]:   # the report agrees with the file
        plan = json.loads((tmp / "o" / u["files"][0]).read_text())
        assert len(plan["mission"]["items"]) == u["item_count"]
    return terrain, n


def _plan(tmp_path, terrain, *extra) -> tuple[int, Path]:
    out = tmp_path / "o"
    return main([str(terrain), "--out", str(out), *ARGS, *extra]), out


def test_capacity_below_the_longest_mission_is_refused(counts, tmp_path, capsys):
    terrain, n = counts
    code, out = _plan(tmp_path, terrain, "--mission-capacity", str(max(n) - 1))
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    k = n.index(max(n)) + 1
    assert f"--mission-capacity: uav-{k}'s mission is {max(n)} items" in err
    assert "never truncated" in err and not out.exists()


def test_ardupilot_home_counts_against_the_capacity(counts, tmp_path, capsys):
    """At exactly the longest mission's length PX4 fits; ArduPilot, whose vehicle also
    stores home at seq 0, needs one more."""
    terrain, n = counts
    code, out = _plan(tmp_path, terrain, "--flavour", "px4", "--mission-capacity", str(max(n)))
    assert code == 0 and out.is_dir()
    code, out2 = _plan(tmp_path / "b", terrain, "--flavour", "ardupilot",
                       "--mission-capacity", str(max(n)))
    err = capsys.readouterr().err
    assert code == 2 and f"is {max(n) + 1} items on the vehicle" in err, err
    assert not out2.exists()


def test_flavour_table_applies_only_with_flavour(counts, tmp_path, capsys, monkeypatch):
    terrain, n = counts
    small = {key: min(n) - 1 for key in enums.MISSION_CAPACITY}
    monkeypatch.setattr(enums, "MISSION_CAPACITY", small)
    code, out = _plan(tmp_path, terrain, "--flavour", "px4")
    err = capsys.readouterr().err
    assert code == 2 and f"the px4 mission capacity of {min(n) - 1} items" in err, err
    assert not out.exists()
    code, out = _plan(tmp_path, terrain)        # no --flavour: the vehicle decides
    assert code == 0 and out.is_dir()


def test_stock_capacities_are_the_documented_ones():
    assert enums.mission_capacity("px4") == 500
    assert enums.mission_capacity("ardupilot", "multirotor") == 718
    assert enums.mission_capacity("ardupilot", "fixed-wing") == 724
    assert enums.wire_item_count(10, "ardupilot") == 11 and enums.wire_item_count(10, "px4") == 10


@pytest.mark.parametrize("value", ["0", "-3"])
def test_bad_capacity_flag_exit_2_before_planning(tmp_path, capsys, value):
    out = tmp_path / "o"
    code = main([str(_area(tmp_path)), "--out", str(out), "--mission-capacity", value])
    err = capsys.readouterr().err
    assert code == 2 and "--mission-capacity" in err and err.count("\n") == 1, err
    assert not out.exists()


# ------------------------------------------------------------------ the simulator's capacity

def _sim_args(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    _add_arguments(p)
    return p.parse_args(["--base-port", "0", "--speedup", "20",
                         f"--home={LAT0},{LON0}", *argv])


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_sim_max_items_answers_no_space(flavour):
    """A mission one item over ``--max-items`` (on the wire) gets MAV_MISSION_NO_SPACE and
    nothing is stored; one that fills it exactly is accepted and verified."""
    terrain = make_terrain()
    mission = make_mission(terrain, [(10.0 * k, 5.0) for k in range(8)])
    wire = enums.wire_item_count(len(mission.items), flavour)
    world, _ = build_world(_sim_args("--flavour", flavour, "--max-items", str(wire - 1)))
    world.start()
    try:
        veh = world.vehicles[0]
        before = list(veh.server.mission)
        with connect(world.url(0), timeout_s=3) as link:
            with pytest.raises(Exception) as exc:
                link.upload_mission(mission)
        msg = str(exc.value)
        assert "MAV_MISSION_NO_SPACE" in msg and f"cannot hold {wire} items" in msg, msg
        assert "nothing was truncated" in msg
        assert veh.server.mission == before
        veh.server.max_items = wire
        with connect(world.url(0), timeout_s=3) as link:
            res = link.upload_mission(mission)
        assert res.ok and res.verified and len(veh.server.mission) == wire
    finally:
        world.stop()


def test_sim_bad_max_items_exit_2(capsys):
    assert run_sim(["--max-items", "0", "--duration", "0", "--base-port", "0"]) == 2
    assert "--max-items" in capsys.readouterr().err
