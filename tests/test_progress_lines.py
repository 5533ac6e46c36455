"""Progress as plain log lines when the output is not a terminal (issue 16, item 4): one
line per stage, one per 10 % of a counted step, times monotone, nothing with --quiet.

The command runs in a subprocess with stdout and stderr on pipes (not terminals), as under
CI or ``| tee log``; the lines are parsed here with a regular expression of their format.
"""
from __future__ import annotations

import io
import re
import subprocess
import sys
from pathlib import Path

from plan_survey.progress import PlainReporter, track
from terrain_files import small_area_file

LINE = re.compile(r"^plan-survey: \[ *(?P<t>\d+\.\d) s\] (?P<text>.+)$")
STEP = re.compile(r"^(?P<desc>.+): (?:(?P<pct>\d+) % \((?P<done>[\d,.]+)/(?P<total>[\d,.]+)\)"
                  r"(?: in \d+\.\d s)?|started(?: \((?P<n>[\d,.]+)\))?|done.*)$")
ANSI = re.compile(r"\x1b\[")


def _area(tmp: Path) -> Path:
    return small_area_file(tmp)


def _run(tmp: Path, *extra: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "plan_survey.cli", str(_area(tmp)), "--uavs", "2",
           "--altitude", "30", "--out", str(tmp / "o"), "--simulate", *extra]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300,
                          stdin=subprocess.DEVNULL)


def _check_steps(lines: list[str]) -> dict[str, list[int]]:
    """Per counted step: its percentages in order (start 0, end 100 or where it ended)."""
    steps: dict[str, list[int]] = {}
    for text in lines:
        m = STEP.match(text)
        if not m:
            continue
        desc = m.group("desc")
        if text.endswith("started") or m.group("n") is not None:
            assert desc not in steps, f"{desc} started twice"
            steps[desc] = [0]
        elif m.group("pct") is not None:
            assert desc in steps, f"{desc} reported before it started"
            pct = int(m.group("pct"))
            assert pct % 10 == 0 and pct > steps[desc][-1], (desc, steps[desc], pct)
            done = float(m.group("done").replace(",", ""))
            total = float(m.group("total").replace(",", ""))
            assert done / total >= pct / 100 - 1e-9   # a line is said once the tenth is done
            steps[desc].append(pct)
    return steps


def test_plain_lines_on_a_pipe_are_monotone(tmp_path):
    r = _run(tmp_path)
    assert r.returncode == 0, r.stderr
    assert not ANSI.search(r.stderr) and not ANSI.search(r.stdout)
    lines = r.stderr.splitlines()
    parsed = [LINE.match(ln) for ln in lines]
    assert all(parsed), [ln for ln, m in zip(lines, parsed) if not m]
    times = [float(m.group("t")) for m in parsed]
    assert times == sorted(times)
    texts = [m.group("text") for m in parsed]
    for stage in ("vantage points", "coverage certificate", "tours", "path certificate",
                  "writing files"):
        assert texts.count(stage) == 1, (stage, texts)
    order = [texts.index(s) for s in ("vantage points", "tours", "path certificate",
                                      "writing files")]
    assert order == sorted(order)
    steps = _check_steps(texts)
    upload = [d for d in steps if d.startswith("uploading 2 mission(s)")]
    assert len(upload) == 1
    # the upload counts items: every tenth is said, once, in order, ending at 100 %
    assert steps[upload[0]] == list(range(0, 101, 10)), steps[upload[0]]
    assert "plan-survey: [" not in r.stdout and "coverage" in r.stdout   # summary on stdout


def test_quiet_silences_the_lines(tmp_path):
    r = _run(tmp_path, "--quiet")
    assert r.returncode == 0, r.stderr
    assert (r.stdout, r.stderr) == ("", "")


class _Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_reporter_says_each_tenth_once():
    out, clock = io.StringIO(), _Clock()
    rep = PlainReporter(out, clock=clock)
    rep("stage one")
    with track(rep, "parts", total=1000) as step:
        for _ in range(1000):
            clock.t += 0.01
            step.advance()
    with track(rep, "jumps", total=10) as step:
        step.advance(3.5)     # one line for 30 %, not three
        step.advance(0.2)     # still 37 %: nothing
        step.advance(6.3)
    with track(rep, "limit", total=100) as step:
        step.advance(12)      # ended early: the total was a limit
    lines = [LINE.match(ln).group("text") for ln in out.getvalue().splitlines()]
    assert lines[0] == "stage one"
    steps = _check_steps(lines)
    assert steps["parts"] == list(range(0, 101, 10))
    assert steps["jumps"] == [0, 30, 100]
    assert steps["limit"] == [0, 10]
    assert lines[-1] == "limit: done at 12 of at most 100 in 0.0 s"
    assert "parts: 100 % (1,000/1,000) in 10.0 s" in lines


def test_reporter_survives_a_closed_stream():
    out = io.StringIO()
    rep = PlainReporter(out)
    out.close()
    rep("after the reader went away")      # no exception: logging stops, the run goes on
    with track(rep, "parts", total=3) as step:
        step.advance(3)
