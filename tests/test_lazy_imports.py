"""Start-up (issue 12, item 12): the heavy libraries are imported by the stage that uses them,
not by importing the CLI, the pipeline or the writers.

numba (and llvmlite) costs ~0.3 s to import plus its kernel cache set-up, scipy.spatial /
scipy.sparse / scipy.optimize ~0.3-0.5 s, matplotlib and pymavlink more: `--help`, argument
and input errors, `inspect` and API users importing a stage must not pay them. Each check runs
a fresh interpreter and reads its ``sys.modules`` (not a timing test)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

HEAVY = {"numba", "llvmlite", "scipy", "matplotlib", "pymavlink", "rich"}
#: what `plan-survey --help` and `import plan_survey` need none of either (pydantic is
#: imported by the first use of a model, numpy by the first stage)
HELP_FREE = HEAVY | {"pydantic", "numpy", "shapely", "pyproj"}

#: modules a plain import of which must stay free of HEAVY
LIGHT_MODULES = [
    "plan_survey", "plan_survey.cli", "plan_survey.pipeline", "plan_survey.io.report",
    "plan_survey.io.summary", "plan_survey.io.terrain_in", "plan_survey.io.html_map",
    "plan_survey.mission.tours.registry", "plan_survey.mission.safety.repair",
    "plan_survey.mission.safety.certificate", "plan_survey.mission.vantage.lattice",
    "plan_survey.mission.vantage.disk_cover", "plan_survey.mission.coverage.flat",
    "plan_survey.mission.items",
]


def _heavy_after(code: str, *args: str, heavy=HEAVY) -> tuple[int, list[str], str]:
    """Run ``code`` in a fresh interpreter; (exit code, the ``heavy`` top-level packages in
    sys.modules afterwards, stderr without that last line)."""
    probe = ("import atexit, json, sys\n"
             "atexit.register(lambda: sys.stderr.write('\\n' + json.dumps(sorted("
             "{m.split('.')[0] for m in sys.modules} & %r))))\n" % (set(heavy),)) + code
    r = subprocess.run([sys.executable, "-c", probe, *args], capture_output=True, text=True,
                       timeout=120, cwd=REPO)
    *rest, last = r.stderr.rstrip("\n").split("\n")
    return r.returncode, json.loads(last), "\n".join(rest)


def test_importing_the_light_modules_imports_no_heavy_library():
    """One interpreter imports them in turn (none heavy after all of them implies none after
    each); the first module that pulls one in is named."""
    code = ("import importlib, sys\n"
            "for m in %r:\n"
            "    importlib.import_module(m)\n"
            "    if {n.split('.')[0] for n in sys.modules} & %r:\n"
            "        sys.stderr.write('first to import one: ' + m)\n"
            "        break\n") % (LIGHT_MODULES, HEAVY)
    rc, heavy, err = _heavy_after(code)
    assert rc == 0, err
    assert heavy == [], f"importing the light modules imported {heavy}; {err}"


def test_help_and_bad_input_import_no_heavy_library(tmp_path):
    rc, heavy, err = _heavy_after("import sys\nimport plan_survey\nfrom plan_survey.cli import "
                                  "main\nsys.exit(main(sys.argv[1:]))", "--help",
                                  heavy=HELP_FREE)
    assert rc == 0 and heavy == [], (heavy, err)
    bad = tmp_path / "bad.geojson"
    bad.write_text('{"type": "FeatureCollection", "features": [')   # truncated JSON
    rc, heavy, err = _heavy_after("import sys\nfrom plan_survey.cli import main\n"
                                  "sys.exit(main(sys.argv[1:]))", str(bad), "--fov", "90",
                                  "--out", str(tmp_path / "out"))
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "bad.geojson" in err, err
    assert heavy == [], heavy
    assert not (tmp_path / "out").exists()


#: libraries the default flat multirotor plan (Katoomba, case (a) of bench/cli_end_to_end.py)
#: never calls: plotting, the MAVLink dialects, the fixed-wing/fleet solver, the exact small
#: TSP (the SOM orders its own points), raster and vector readers beyond GeoJSON, Dask, the
#: progress bar (--quiet); each costs start-up if a stage imports it unconditionally
NOT_IN_A_FLAT_MULTIROTOR_RUN = {"matplotlib", "pymavlink", "ortools", "fast_tsp", "rasterio",
                                "pyogrio", "dask", "distributed", "rich"}


def test_a_planning_run_imports_what_it_uses(tmp_path):
    """The lazy imports still happen when a stage runs: a multirotor plan loads numba (the
    SOM kernels) and scipy (the lattice's k-d tree), and nothing written differs in kind;
    it loads none of the libraries it does not call."""
    rc, heavy, err = _heavy_after(
        "import sys\nfrom plan_survey.cli import main\nsys.exit(main(sys.argv[1:]))",
        str(REPO / "examples" / "katoomba-700x900.geojson"), "--fov", "90", "--altitude", "109",
        "--quiet", "--out", str(tmp_path / "out"), heavy=HEAVY | NOT_IN_A_FLAT_MULTIROTOR_RUN)
    assert rc == 0, err
    assert {"numba", "scipy"} <= set(heavy), heavy
    assert not NOT_IN_A_FLAT_MULTIROTOR_RUN & set(heavy), heavy
    assert sorted(p.suffix for p in (tmp_path / "out").glob("uav-1.*")) == [".plan", ".waypoints"]


def test_public_models_resolve_on_first_use():
    rc, heavy, err = _heavy_after("import plan_survey\n"
                                  "assert plan_survey.Camera(fov_deg=90).fov_deg == 90\n"
                                  "from plan_survey import Limits, Multirotor, FixedWing\n"
                                  "from plan_survey import models\n"
                                  "assert Limits is models.Limits and FixedWing is models.FixedWing\n",
                                  heavy=HELP_FREE)
    assert rc == 0, err
    assert "pydantic" in heavy and not HEAVY & set(heavy), heavy


def test_registry_re_exports_velocity_lazily():
    from plan_survey.mission.tours import registry
    from plan_survey.mission.tours.multirotor import velocity
    assert registry.rest_to_rest_time_s is velocity.rest_to_rest_time_s
    assert registry.straight_leg_time_s is velocity.straight_leg_time_s
    with pytest.raises(AttributeError):
        registry.no_such_name  # noqa: B018
