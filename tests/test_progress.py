"""The progress interface: plain callables, the rich reporter, and the current() context."""
from __future__ import annotations

import io

from plan_survey.progress import (ProgressReporter, announce, current, reporting, track,
                                  wants_progress)


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_plain_callable_sees_each_step_once():
    seen = []
    with track(seen.append, "uploading", total=3) as step:
        for _ in range(3):
            step.advance()
    announce(seen.append, "tours")
    announce(None, "nothing")
    with track(None, "ignored", total=2) as step:
        step.advance()
    assert seen == ["uploading", "tours"]


def test_reporter_counts_parts_and_closes_cleanly():
    out = _Tty()
    r = ProgressReporter(out)
    r("vantage points")
    with track(r, "lattice candidates", total=5) as step:
        for _ in range(5):
            step.advance()
    bar = r._bar
    task = [t for t in bar.tasks if "lattice" in t.description][0]
    assert task.completed == 5 and task.finished
    r("tours")
    r.close()
    r.close()  # idempotent
    assert all(t.finished for t in bar.tasks)
    r("after close")  # ignored, no error
    assert len(bar.tasks) == 3


def test_current_progress_is_scoped():
    seen = []
    assert current() is None
    with reporting(seen.append):
        with track(current(), "SOM epochs", total=10):
            pass
    assert current() is None and seen == ["SOM epochs"]


def test_progress_only_for_a_person_at_a_terminal():
    tty, pipe = _Tty(), io.StringIO()
    assert wants_progress(stdout=tty, stderr=tty)
    assert not wants_progress(stdout=pipe, stderr=tty)
    assert not wants_progress(stdout=tty, stderr=pipe)
    assert not wants_progress(quiet=True, stdout=tty, stderr=tty)
    assert not wants_progress(json_output=True, stdout=tty, stderr=tty)
