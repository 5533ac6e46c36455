"""What the CLI prints: a summary for people, a live display at a terminal (plain progress
lines into a pipe), JSON only with --json.

Terminal behaviour is tested on the real command in a subprocess on a pseudo-terminal;
output into a pipe with ``main()`` in-process under capsys (whose stdout/stderr are not
terminals, as with a pipe), which saves the interpreter start-up of a subprocess.
"""
from __future__ import annotations

import json
import os
import pty
import re
import select
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
TERRAIN = str(REPO / "examples" / "holed-area.geojson")
ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")


def _cmd(out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "plan_survey.cli", TERRAIN, "--fov", "90", "--uavs", "2",
            "--out", str(out), *extra]


class _Result:
    def __init__(self, returncode, stdout, stderr):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


@pytest.fixture
def run(capsys):
    """main() in-process with stdout/stderr captured (not terminals)."""
    from plan_survey.cli import main

    def go(out: Path, *extra: str) -> _Result:
        capsys.readouterr()
        code = main(_cmd(out, *extra)[3:])
        cap = capsys.readouterr()
        return _Result(code, cap.out, cap.err)
    return go


def _run_in_terminal(cmd: list[str]) -> tuple[int, str]:
    """Run with stdin/stdout/stderr on a pseudo-terminal; returns (exit code, all output)."""
    master, slave = pty.openpty()
    env = {**os.environ, "COLUMNS": "120", "TERM": "xterm-256color"}
    proc = subprocess.Popen(cmd, stdin=slave, stdout=slave, stderr=slave, cwd=REPO, env=env)
    os.close(slave)
    chunks = []
    while True:
        ready, _, _ = select.select([master], [], [], 120)
        if not ready:
            proc.kill()
            raise TimeoutError("no output for 120 s")
        try:
            data = os.read(master, 65536)
        except OSError:  # EIO: the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    return proc.wait(timeout=60), b"".join(chunks).decode("utf-8", "replace")


def test_summary_on_a_pipe_agrees_with_the_report_and_has_plain_progress(tmp_path, run):
    out = tmp_path / "o"
    r = run(out)
    assert r.returncode == 0, r.stderr
    # progress into a pipe: plain log lines on stderr, no escape codes (test_progress_lines)
    assert not ANSI.search(r.stderr)
    assert all(ln.startswith("plan-survey: [") for ln in r.stderr.splitlines()), r.stderr
    assert "plan-survey: [" not in r.stdout
    text = r.stdout
    assert not ANSI.search(text)
    report = json.loads((out / "report.json").read_text())
    assert f"area          {report['area_m2'] / 1e6:.4f} km²" in text
    assert f"vantage       {report['vantage_point_count']} points" in text
    lo, hi = report["altitude_m"]["min"], report["altitude_m"]["max"]
    assert f"altitude {lo:.1f}–{hi:.1f} m AGL" in text
    assert f"coverage      {100 * report['coverage_fraction']:.4f} % certified" in text
    for u in report["uavs"]:
        row = next(ln for ln in text.splitlines() if ln.strip().startswith(f"uav-{u['id']} "))
        cells = row.split()
        assert f"{u['path_length_m']:,.0f}" in cells
        assert f"{u['mission_time_s'] / 60:.1f}" in cells
        assert str(u["item_count"]) in cells
    files_line = next(ln for ln in text.splitlines() if ln.strip().startswith("files"))
    for name in ("uav-1.plan", "uav-2.waypoints", "plan.geojson", "plan.html", "report.json"):
        assert name in files_line and (out / name).is_file()
    assert "plan.png" not in files_line and not (out / "plan.png").exists()


def test_quiet_prints_nothing(tmp_path, run):
    r = run(tmp_path / "o", "--quiet", "--plot")
    assert r.returncode == 0, r.stderr
    assert (r.stdout, r.stderr) == ("", "")
    assert (tmp_path / "o" / "plan.png").stat().st_size > 10_000


def test_json_prints_only_the_report(tmp_path, run):
    r = run(tmp_path / "o", "--json")
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""
    doc = json.loads(r.stdout)  # the whole of stdout is one JSON document
    assert doc == json.loads((tmp_path / "o" / "report.json").read_text())


def test_terminal_shows_progress_then_the_summary(tmp_path):
    code, text = _run_in_terminal(_cmd(tmp_path / "o"))
    assert code == 0, text
    plain = ANSI.sub("", text)
    for stage in ("vantage points", "coverage certificate", "tours", "writing files"):
        assert stage in plain
    assert "✓" in plain
    assert "plan-survey: holed-area.geojson" in plain
    assert plain.index("vantage points") < plain.rindex("plan-survey: holed-area.geojson")


def test_json_on_a_terminal_is_still_only_json(tmp_path):
    code, text = _run_in_terminal(_cmd(tmp_path / "o", "--json"))
    assert code == 0, text
    assert not ANSI.search(text)
    assert json.loads(text.replace("\r\n", "\n"))["vantage_point_count"] > 0


def test_quiet_on_a_terminal_prints_nothing(tmp_path):
    code, text = _run_in_terminal(_cmd(tmp_path / "o", "--quiet"))
    assert code == 0 and text == ""


def test_no_plot_no_matplotlib_and_no_terminal_no_rich(tmp_path):
    """Planning without --plot never imports matplotlib; output into a pipe never imports rich."""
    code = ("import sys; from plan_survey.cli import main; rc = main(sys.argv[1:]); "
            "sys.stderr.write(repr(sorted({m.split('.')[0] for m in sys.modules} "
            "& {'matplotlib', 'rich'})))")
    r = subprocess.run([sys.executable, "-c", code, *_cmd(tmp_path / "o")[3:]],
                       capture_output=True, text=True, timeout=120, cwd=REPO)
    assert r.returncode == 0, r.stderr
    *progress, imported = r.stderr.splitlines()
    assert imported == "[]"      # plain progress lines need no rich
    assert all(ln.startswith("plan-survey: [") for ln in progress), r.stderr
    assert r.stdout.startswith("plan-survey: holed-area.geojson")  # the summary, no progress


@pytest.mark.parametrize("flag", ["--json", "--quiet", None])
def test_bad_input_is_one_line_on_stderr_whatever_the_mode(tmp_path, capsys, flag):
    from plan_survey.cli import main

    bad = tmp_path / "bad.geojson"
    bad.write_text('{"type": "FeatureCollection", "features": [')
    code = main([str(bad), "--out", str(tmp_path / "o")] + ([flag] if flag else []))
    cap = capsys.readouterr()
    assert code == 2 and cap.out == ""
    assert len(cap.err.strip().splitlines()) == 1 and str(bad) in cap.err
