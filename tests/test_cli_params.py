"""Nonsensical parameters: exit 2, one line naming the flag, nothing written."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from plan_survey.cli import main

EXAMPLE = str(Path(__file__).resolve().parents[1] / "examples" / "katoomba-700x900.geojson")


@pytest.mark.parametrize("flags, flag_named", [
    (["--fov", "0"], "--fov"),
    (["--fov", "-10"], "--fov"),
    (["--fov", "180"], "--fov"),
    (["--fov", "200"], "--fov"),
    (["--min-alt", "90", "--max-alt", "50"], "min-alt"),
    (["--uavs", "0"], "--uavs"),
    (["--uavs", "-2"], "--uavs"),
    (["--delta", "3", "--separation", "5"], "--delta"),
    (["--delta", "0"], "--delta"),
    (["--altitude", "200"], "--altitude"),
    (["--clearance", "1", "--delta", "1.5"], "--clearance"),
    (["--vehicle", "fixed-wing", "--speed", "0"], "--speed"),
    (["--vehicle", "fixed-wing", "--turn-radius", "-5"], "--turn-radius"),
    (["--vehicle", "multirotor", "--v-hor", "0"], "--v-hor"),
    (["--fov", "abc"], "--fov"),
    (["--planner", "no-such-planner"], "--planner"),
    (["--upload", "udpout:127.0.0.1:1,udpout:127.0.0.1:2"], "--upload"),
])
def test_bad_parameter_exits_2_with_one_line(tmp_path, capsys, flags, flag_named):
    out = tmp_path / "out"
    code = main([EXAMPLE, "--out", str(out), "--quiet", *flags])
    err = capsys.readouterr().err
    assert code == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert flag_named in lines[0], lines[0]
    assert "Traceback" not in err
    assert not out.exists()


def test_argparse_errors_are_one_line_exit_2(capsys):
    assert main([EXAMPLE, "--vehicle", "helicopter"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--vehicle" in err[0]


def test_good_run_writes_every_file_and_report_keys(tmp_path, capsys):
    out = tmp_path / "out"
    assert main([EXAMPLE, "--out", str(out), "--json", "--fov", "90", "--altitude", "109",
                 "--planner", "etsp"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert {p.name for p in out.iterdir()} >= {"uav-1.plan", "uav-1.waypoints", "plan.geojson",
                                                "report.json"}
    assert report == json.loads((out / "report.json").read_text())
    for key in ("coverage_fraction", "vantage_point_count", "altitude_m", "planning_time_s",
                "uavs"):
        assert key in report
    assert report["coverage_fraction"] == 1.0
    assert report["altitude_m"]["min"] == report["altitude_m"]["max"] == 109.0
    uav = report["uavs"][0]
    assert {"id", "path_length_m", "mission_time_s", "item_count", "files"} <= set(uav)
    # takeoff + gimbal + (waypoint + capture) per vantage point + RTL
    assert uav["item_count"] == 2 * report["vantage_point_count"] + 3
    assert uav["photo_count"] == report["vantage_point_count"]


# -- errors below the CLI name the model field or API parameter; the CLI names the flag --------

def _flag_literals_below_cli():
    """(file, line, literal) of every ``InputError("--flag", ...)`` outside the CLI modules."""
    import ast
    root = Path(__file__).resolve().parents[1] / "plan_survey"
    found = []
    for path in sorted(root.rglob("*.py")):
        if path.name.endswith("cli.py"):  # cli.py, sim/cli.py, io/*_cli.py: the subcommands
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.Call) and getattr(node.func, "id", None) == "InputError"
                    and node.args and isinstance(node.args[0], ast.Constant)
                    and str(node.args[0].value).startswith("--")):
                found.append((str(path.relative_to(root)), node.lineno, node.args[0].value))
    return found


def test_library_errors_name_fields_not_flags():
    assert _flag_literals_below_cli() == []


def test_api_error_names_the_parameter_and_the_cli_the_flag(tmp_path, capsys):
    from plan_survey.errors import InputError
    from plan_survey.io.geojson_in import load_terrain
    from plan_survey.models import Camera, Limits, Multirotor
    from plan_survey.pipeline import plan_survey
    terrain = load_terrain(EXAMPLE)
    with pytest.raises(InputError) as info:
        plan_survey(terrain, camera=Camera(fov_deg=90), vehicle=Multirotor(),
                    limits=Limits(altitude_m=109), planner="alternating")  # a fixed-wing planner for a multirotor
    assert info.value.source == "planner" and "--" not in str(info.value)
    code = main([EXAMPLE, "--out", str(tmp_path / "o"), "--quiet", "--fov", "90",
                 "--altitude", "109", "--planner", "alternating"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--planner" in err[0] and "planner 'alternating'" \
        in err[0]
