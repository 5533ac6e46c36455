"""Same input, same seed, same plan: two runs of every shipped example write byte-identical
.plan and .waypoints files (issue 12, item 10).

Each pair runs in-process through the CLI with the planners' in-process memo emptied in
between, so the second run recomputes every tour (a wall-clock budget anywhere in the
pipeline showed up here as different tours on a loaded machine)."""
from __future__ import annotations

from pathlib import Path

import pytest

from plan_survey.cli import main

REPO = Path(__file__).resolve().parents[1]
EX = REPO / "examples"

CASES = {
    "katoomba-som": ["katoomba-700x900.geojson", "--fov", "90"],
    "holed-partition-ortools": ["holed-area.geojson", "--fov", "90", "--uavs", "3",
                                "--fleet", "partition", "--planner", "etsp"],
    "holed-fixed-wing": ["holed-area.geojson", "--fov", "90", "--vehicle", "fixed-wing",
                         "--planner", "alternating"],
    "two-areas-shared-loop": ["two-areas-600x600.geojson", "--fov", "90", "--uavs", "2",
                              "--planner", "etsp"],
    "thesis-occlusion": ["thesis-occlusion-20x20.geojson", "--method", "colouring",
                         "--fov", "90", "--min-alt", "4", "--max-alt", "25",
                         "--separation", "1", "--clearance", "0.5", "--delta", "0.25",
                         "--a-ver", "0.5", "--a-hor", "1.2", "--v-ver", "0.5",
                         "--v-hor", "1.2", "--planner", "som"],
    "urban-block": ["urban-block.geojson", "--fov", "90"],
    "mountain-dem": ["mountain-jacksboro.geojson", "--dem", str(EX / "jacksboro-dem.tif"),
                     "--fov", "90", "--alt-frame", "amsl", "--planner", "etsp"],
}


def _forget_memos():
    from plan_survey.mission.tours.fixedwing import dtsp
    dtsp.clear_etsp_memo()


def _mission_files(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(out.iterdir())
            if p.suffix in (".plan", ".waypoints")}


def test_every_shipped_example_is_covered():
    shipped = {p.name for p in EX.glob("*.geojson")}
    assert shipped == {args[0] for args in CASES.values()}


SLOW = {"mountain-dem"}


@pytest.mark.parametrize("case", [pytest.param(c, marks=pytest.mark.slow) if c in SLOW else c
                                  for c in sorted(CASES)])
def test_two_runs_write_identical_missions(tmp_path, capsys, case):
    args = list(CASES[case])
    args[0] = str(EX / args[0])
    files = []
    for k in range(2):
        _forget_memos()
        out = tmp_path / f"run{k}"
        assert main([*args, "--seed", "0", "--quiet", "--out", str(out)]) == 0, \
            capsys.readouterr().err
        files.append(_mission_files(out))
    assert files[0] and files[0].keys() == files[1].keys()
    for name in files[0]:
        assert files[0][name] == files[1][name], f"{case}: {name} differs between runs"
