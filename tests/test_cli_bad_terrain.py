"""Bad terrain files through the CLI: exit code 2, one line on stderr naming the file and
the problem, and nothing written to --out (a missing --out is not created, an existing one
is left exactly as it was).

Every case of test_bad_input runs in-process through ``plan_survey.cli.main`` (fast); a few
also run as a real subprocess through the installed ``plan-survey`` console script.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from terrain_files import write
from test_bad_input import CASES

from plan_survey.cli import main


def _snapshot(directory: Path) -> dict:
    return {
        p.relative_to(directory): (p.stat().st_size, p.stat().st_mtime_ns, p.read_bytes())
        for p in sorted(directory.rglob("*")) if p.is_file()
    }


def _check_one_line(stderr: str, terrain: Path, words) -> None:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert str(terrain) in lines[0]
    assert "Traceback" not in stderr
    for word in words:
        assert word in lines[0], (word, lines[0])


@pytest.mark.parametrize("content, words, index", [c[1:] for c in CASES],
                         ids=[c[0] for c in CASES])
def test_cli_bad_terrain_exit_2_and_out_not_created(tmp_path, capsys, content, words, index):
    terrain = write(tmp_path, content)
    out = tmp_path / "plan-out"
    code = main([str(terrain), "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 2
    _check_one_line(captured.err, terrain, words)
    if index is not None:
        assert f"feature {index}" in captured.err
    assert captured.out == ""
    assert not out.exists()


def test_cli_bad_terrain_leaves_existing_out_untouched(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    # an older plan (a directory holding anything else is refused by --out first:
    # tests/test_output_set.py)
    (out / "uav-1.plan").write_text("previous plan, must survive\n")
    (out / "report.json").write_text('{"plan_survey_version": "0.1.0"}\n')
    before = _snapshot(out)
    terrain = write(tmp_path, '{"type": "FeatureCollection", "features": [}')
    assert main([str(terrain), "--out", str(out)]) == 2
    _check_one_line(capsys.readouterr().err, terrain, ["invalid JSON at line 1"])
    assert _snapshot(out) == before


def test_cli_missing_file(tmp_path, capsys):
    terrain = tmp_path / "nowhere.geojson"
    out = tmp_path / "out"
    assert main([str(terrain), "--out", str(out)]) == 2
    _check_one_line(capsys.readouterr().err, terrain, ["file not found"])
    assert not out.exists()


def _console_script() -> list[str]:
    script = Path(sys.executable).with_name("plan-survey")
    if script.exists():
        return [str(script)]
    found = shutil.which("plan-survey")
    return [found] if found else [sys.executable, "-m", "plan_survey.cli"]


@pytest.mark.parametrize("case", ["lat-lon-swapped", "unknown-role", "obstacle-outside"])
def test_console_script_bad_terrain(tmp_path, case):
    content, words, index = next(c[1:] for c in CASES if c[0] == case)
    terrain = write(tmp_path, content)
    out = tmp_path / "out"
    proc = subprocess.run(_console_script() + [str(terrain), "--out", str(out)],
                          check=False, capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2, proc.stderr
    _check_one_line(proc.stderr, terrain, words)
    assert f"feature {index}" in proc.stderr
    assert not out.exists()


def test_module_entry_point_area_needs_force(tmp_path):
    from terrain_files import box_m, collection, feature, polygon

    terrain = write(tmp_path, collection(feature(polygon(box_m(0, 0, 51000, 51000)))))
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "plan_survey.cli", str(terrain),
                           "--out", str(out)], check=False, capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2
    _check_one_line(proc.stderr, terrain, ["use --force"])
    assert not out.exists()
