"""End-to-end CLI time and peak memory for issue 2's cases (a) and (b).

    python bench/cli_end_to_end.py [--repeat 3] [--only-a]

``--only-a`` runs case (a) with the default planner only (``--repeat 5`` for issue 12's
median of 5) and shows the import share: the imports of one such run under ``-X importtime``
(top-level modules, cumulative, including the ones imported inside main() and the ones numba
loads on its first kernel call) against that run's wall time, the wall and CPU time until
main() is called (interpreter and ``import plan_survey.cli``), and the time of
``import plan_survey.cli`` alone (what ``--help`` and argument errors pay), and the
dependency floor: a fresh interpreter that only imports the libraries a default multirotor
run uses (numpy, shapely, pyproj, pydantic, scipy.spatial, scipy.optimize, numba) and calls
one cached kernel (numba's registries) — what any such run pays before planning starts.
It also says whether the children write and use bytecode caches: with
``PYTHONDONTWRITEBYTECODE`` set and an editable install, plan_survey's own modules are
compiled from source on every run (an installed wheel has its ``.pyc``); ``--pyc`` runs the
children without that variable (one warm-up run writes the caches, gitignored).
Every run also reports its CPU time (user + sys of the child, from ``wait4``), which a
loaded machine inflates much less than the wall time; the load average is printed before
and after.

(a) examples/katoomba-700x900.geojson at z = 109 m, α = 90°; (b) a 5 km × 5 km square
(drawn here in the local UTM frame near Katoomba) at z = 100 m, α = 90° (R = 100 m).
Each runs the installed ``plan-survey`` as a fresh process (imports included) with the
default multirotor planner and, as the named baseline measured in the same run, with
``--planner etsp`` (straight legs in a TSP order). Peak memory is the child's max RSS.
Targets (issue 2): (a) ≤ 1 s, (b) ≤ 20 s and ≤ 1 GiB.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def square_geojson(path: Path, side_m: float = 5000.0) -> None:
    from plan_survey.terrain.frame import LocalFrame
    frame = LocalFrame.for_lonlat_bounds(150.31, -33.71, 150.31, -33.71)
    x0, y0 = 251000.0, 6267000.0
    pts = [(x0, y0), (x0 + side_m, y0), (x0 + side_m, y0 + side_m), (x0, y0 + side_m), (x0, y0)]
    ring = [[float(v) for v in frame.to_wgs84(x, y)] for x, y in pts]
    doc = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"role": "area"},
         "geometry": {"type": "Polygon", "coordinates": [ring]}}]}
    path.write_text(json.dumps(doc))


#: the children's environment (``--pyc`` drops PYTHONDONTWRITEBYTECODE from it)
CHILD_ENV = dict(os.environ)


def run_once(args: list[str]) -> tuple[float, float, dict, float, tuple[float, float]]:
    """Wall seconds, child max RSS (MiB), report, child CPU seconds (user + sys) of one CLI
    run in a fresh process, and (wall, CPU) seconds from the start until main() is called."""
    out = Path(tempfile.mkdtemp(prefix="bench-cli-"))
    at_main = out.parent / (out.name + ".at-main")
    cmd = _cmd(args, out)
    t0_epoch = time.time()
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=REPO, env={**CHILD_ENV, "BENCH_AT_MAIN": str(at_main)})
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"run failed: {' '.join(cmd)}")
    report = json.loads((out / "report.json").read_text())
    epoch, cpu_main = (float(v) for v in at_main.read_text().split())
    return (wall, usage.ru_maxrss / 1024.0, report, usage.ru_utime + usage.ru_stime,
            (epoch - t0_epoch, cpu_main))


#: the child: writes the epoch and its CPU time when main() is called (BENCH_AT_MAIN)
_CHILD = ("import os, resource, sys, time; from plan_survey.cli import main; "
          "r = resource.getrusage(resource.RUSAGE_SELF); p = os.environ.get('BENCH_AT_MAIN'); "
          "p and open(p, 'w').write(f'{time.time()} {r.ru_utime + r.ru_stime}'); "
          "sys.exit(main(sys.argv[1:]))")


def _cmd(args: list[str], out: Path) -> list[str]:
    return [sys.executable, "-c", _CHILD, *args, "--out", str(out), "--quiet"]


def import_share(args: list[str]) -> tuple[float, float, list[tuple[float, str]]]:
    """(seconds in top-level imports, wall seconds, the biggest top-level imports) of one run
    under ``python -X importtime``."""
    out = Path(tempfile.mkdtemp(prefix="bench-cli-"))
    cmd = _cmd(args, out)
    cmd.insert(1, "-Ximporttime")
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, env=CHILD_ENV)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"run failed: {' '.join(cmd)}")
    top = []
    for line in proc.stderr.splitlines():
        if not line.startswith("import time:") or "|" not in line:
            continue
        _, cum, name = line.split("|")
        if name.startswith("  ") or not cum.strip().isdigit():
            continue  # nested under a top-level import, or the header
        top.append((int(cum) / 1e6, name.strip()))
    top.sort(reverse=True)
    return sum(t for t, _ in top), wall, top[:6]


def cli_import_s(repeat: int) -> tuple[float, float]:
    """Median wall and CPU seconds of ``python -c "import plan_survey.cli"`` (interpreter
    included)."""
    return _median_child_s([sys.executable, "-c", "import plan_survey.cli"], repeat, 0,
                           "import plan_survey.cli failed")


def _median_child_s(cmd, repeat: int, exit_code: int, failure: str,
                    **popen) -> tuple[float, float]:
    """Median wall and CPU (user + sys) seconds of ``repeat`` runs of ``cmd`` in a child
    process; SystemExit(``failure``) unless each exits ``exit_code``."""
    walls, cpus = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, cwd=REPO, env=CHILD_ENV, **popen)
        _, status, usage = os.wait4(proc.pid, 0)
        walls.append(time.perf_counter() - t0)
        cpus.append(usage.ru_utime + usage.ru_stime)
        if os.waitstatus_to_exitcode(status) != exit_code:
            raise SystemExit(failure)
    return sorted(walls)[len(walls) // 2], sorted(cpus)[len(cpus) // 2]


#: what a default multirotor run imports and initialises before its own work: the libraries
#: and numba's typing/lowering registries (installed by the first call of any cached kernel)
_FLOOR = ("import numpy, shapely, pyproj, pydantic, scipy.spatial, scipy.optimize, numba; "
          "from plan_survey.io._dp_kernel import split_tolerances; "
          "split_tolerances(numpy.zeros((3, 2)), 0.1)")


def dependency_floor_s(repeat: int) -> tuple[float, float]:
    """Median wall and CPU seconds of a fresh interpreter running ``_FLOOR``."""
    return _median_child_s([sys.executable, "-c", _FLOOR], repeat, 0, "the floor probe failed")


def bytecode_state() -> str:
    """Whether the children write bytecode caches and whether plan_survey's exist."""
    off = bool(CHILD_ENV.get("PYTHONDONTWRITEBYTECODE"))
    have = any((REPO / "plan_survey" / "__pycache__").glob("cli.*.pyc"))
    return (f"bytecode: PYTHONDONTWRITEBYTECODE {'set' if off else 'unset'} for the children, "
            f"plan_survey .pyc {'present' if have else 'absent'}"
            + (" (its modules are compiled from source on every run)" if off and not have
               else ""))


def bad_input_s(repeat: int, tmp: Path) -> tuple[float, float]:
    """Median wall and CPU seconds of a CLI run on a truncated GeoJSON (exit 2: what input
    errors pay, the pipeline's import included)."""
    bad = tmp / "truncated.geojson"
    bad.write_text('{"type": "FeatureCollection", "features": [')
    return _median_child_s(_cmd([str(bad)], tmp / "never-written"), repeat, 2,
                           "the truncated GeoJSON did not exit 2", stderr=subprocess.DEVNULL)


def _load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min)"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--only-a", action="store_true",
                    help="case (a), default planner, with the import share")
    ap.add_argument("--pyc", action="store_true",
                    help="children without PYTHONDONTWRITEBYTECODE (as an installed package)")
    ns = ap.parse_args()
    if ns.pyc:
        CHILD_ENV.pop("PYTHONDONTWRITEBYTECODE", None)
    tmp = Path(tempfile.mkdtemp(prefix="bench-cli-in-"))
    square = tmp / "square-5km.geojson"
    square_geojson(square)
    cases = {
        "(a) katoomba 700x900, z 109, fov 90": (
            [str(REPO / "examples" / "katoomba-700x900.geojson"), "--fov", "90", "--altitude", "109"],
            1.0, None),
        "(b) 5 km square, z 100, fov 90": ([str(square), "--fov", "90", "--altitude", "100"],
                                           20.0, 1024.0),
    }
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} CPUs, repeat {ns.repeat} (median), "
          f"{_load()}")
    if ns.only_a:
        cases = dict(list(cases.items())[:1])
    if ns.pyc:   # warm-up: writes the bytecode caches the measured runs then read
        run_once(list(cases.values())[0][0])
    print(f"  {bytecode_state()}", flush=True)
    for name, (args, target_s, target_mib) in cases.items():
        planners = (("default (som)", []),) if ns.only_a else (
            ("default (som)", []), ("baseline etsp", ["--planner", "etsp"]))
        for label, extra in planners:
            runs = sorted((run_once(args + extra) for _ in range(ns.repeat)), key=lambda r: r[0])
            wall, rss, rep, _, _ = runs[len(runs) // 2]
            cpu = sorted(r[3] for r in runs)[len(runs) // 2]
            line = (f"{name:38s} {label:14s} wall {wall:6.2f} s (target {target_s:g} s: "
                    f"x{wall / target_s:.2f})  CPU {cpu:6.2f} s  peak RSS {rss:7.1f} MiB")
            if target_mib:
                line += f" (x{rss / target_mib:.2f} of 1 GiB)"
            line += (f"  points {rep['vantage_point_count']}  planning {rep['planning_time_s']:.2f} s"
                     f"  tour {rep['uavs'][0]['mission_time_s']:.0f} s")
            print(line, flush=True)
            if ns.only_a:
                walls = ", ".join(f"{r[0]:.2f}" for r in runs)
                cpus = ", ".join(f"{r[3]:.2f}" for r in runs)
                print(f"  runs (sorted by wall): wall {walls} s; CPU (user+sys) {cpus} s",
                      flush=True)
                to_main = sorted(r[4] for r in runs)[len(runs) // 2]
                cpu_main = sorted(r[4][1] for r in runs)[len(runs) // 2]
                print(f"  until main() (interpreter + import plan_survey.cli), median: "
                      f"wall {to_main[0]:.2f} s, CPU {cpu_main:.2f} s "
                      f"({100 * cpu_main / cpu:.0f} % of the run's CPU)", flush=True)
                imp_s, imp_wall, top = import_share(args + extra)
                print(f"  imports under -X importtime: {imp_s:.2f} s of a {imp_wall:.2f} s run "
                      f"({100 * imp_s / imp_wall:.0f} %); biggest: "
                      + ", ".join(f"{n} {t:.2f}" for t, n in top), flush=True)
                w_imp, c_imp = cli_import_s(ns.repeat)
                print(f"  python -c 'import plan_survey.cli' (what --help pays): "
                      f"wall {w_imp:.2f} s, CPU {c_imp:.2f} s median", flush=True)
                w_bad, c_bad = bad_input_s(ns.repeat, tmp)
                print(f"  a truncated GeoJSON (exit 2, what input errors pay): "
                      f"wall {w_bad:.2f} s, CPU {c_bad:.2f} s median", flush=True)
                w_fl, c_fl = dependency_floor_s(ns.repeat)
                print(f"  dependency floor (the run's libraries + numba registries, no "
                      f"planning): wall {w_fl:.2f} s, CPU {c_fl:.2f} s median "
                      f"({100 * c_fl / cpu:.0f} % of the run's CPU)", flush=True)
    print(f"after: {_load()}")


if __name__ == "__main__":
    main()
