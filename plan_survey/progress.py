"""Progress on long steps: one small interface from the pipeline down to the terminal.

Every stage that takes ``progress`` accepts ``None`` or any callable ``progress(message)``
that announces "this step begins" (the pipeline's original interface, kept as it was).
A step with a known number of parts (lattice candidates, SOM epochs, mission items uploaded,
simulated seconds) reports through :func:`track`, which works with any such callable::

    from plan_survey.progress import track
    with track(progress, "SOM epochs", total=epochs) as step:
        for epoch in range(epochs):
            ...
            step.advance()

A plain callable sees only the message, once; a :class:`ProgressReporter` (what the CLI
passes when stdout and stderr are terminals) draws a live bar on stderr; otherwise (a pipe,
a log file, CI) the CLI passes a :class:`PlainReporter`: plain lines on stderr, one per
stage and one per 10 % of a counted step. ``--quiet`` and ``--json`` get ``None``: nothing
is written to stderr and stdout stays clean. ``track`` is cheap when ``progress`` is None, so inner loops may call it freely.

Functions whose signature is a fixed contract (the planners) can report without a
``progress`` argument: ``track(current(), "SOM epochs", total=n)`` — the CLI makes its
reporter current; library callers opt in with ``with reporting(my_callable): ...``.
"""
from __future__ import annotations

import atexit
import sys
import threading
from contextlib import contextmanager
from contextvars import ContextVar
from typing import Callable, Iterator, Optional, TextIO

Progress = Optional[Callable[[str], None]]

#: the progress of the run in hand, for inner loops whose signature is a fixed contract
#: (planner functions): ``track(current(), "lattice candidates", total=n)``
_CURRENT: ContextVar = ContextVar("plan_survey_progress", default=None)


def current() -> Progress:
    """The progress callable set by :func:`reporting` (the CLI sets its own), or None."""
    return _CURRENT.get()


@contextmanager
def reporting(progress: Progress):
    """Make ``progress`` the :func:`current` one inside the block (library callers)."""
    token = _CURRENT.set(progress)
    try:
        yield progress
    finally:
        _CURRENT.reset(token)


class Step:
    """Handle of one step inside :func:`track`; ``advance`` by parts done."""

    def advance(self, n: float = 1.0) -> None:  # noqa: D401 - no-op base
        pass

    def update(self, *, completed: Optional[float] = None, total: Optional[float] = None,
               message: Optional[str] = None) -> None:
        pass


_NULL_STEP = Step()


@contextmanager
def track(progress: Progress, description: str, total: Optional[float] = None) -> Iterator[Step]:
    """Report a step of ``total`` parts (None: unknown) to ``progress``; yields a Step."""
    if progress is None:
        yield _NULL_STEP
        return
    start = getattr(progress, "step", None)
    if start is None:  # a plain callable: announce once, ignore the parts
        progress(description)
        yield _NULL_STEP
        return
    step = start(description, total)
    try:
        yield step
    finally:
        step.finish()


def announce(progress: Progress, message: str) -> None:
    """``progress(message)`` if there is a progress callable."""
    if progress is not None:
        progress(message)


class _RichStep(Step):
    def __init__(self, reporter: "ProgressReporter", task_id, total):
        self._r, self._id, self._total = reporter, task_id, total

    def advance(self, n: float = 1.0) -> None:
        self._r._bar.advance(self._id, n)

    def update(self, *, completed=None, total=None, message=None) -> None:
        kw = {}
        if completed is not None:
            kw["completed"] = completed
        if total is not None:
            kw["total"] = total
            self._total = total
        if message is not None:
            kw["description"] = message
        self._r._bar.update(self._id, **kw)

    def finish(self) -> None:
        task = self._r._bar.tasks[self._r._index(self._id)]
        total = task.total if task.total is not None else max(task.completed, 1.0)
        self._r._bar.update(self._id, total=total, completed=total)


_ACTIVE: list = []


class ProgressReporter:
    """A live display on a terminal (rich): each ``reporter(message)`` ends the previous
    stage (with its elapsed time) and starts a spinner for the next; ``step`` adds a bar.

    Thread-safe (uploads to several vehicles may report at once). ``close`` stops the
    display; it is also called at interpreter exit so an error never leaves the cursor hidden.
    """

    def __init__(self, stream: TextIO = sys.stderr):
        # rich is imported only here: planning without a terminal never pays for it
        from rich.console import Console
        from rich.progress import (BarColumn, MofNCompleteColumn, Progress, ProgressColumn,
                                   SpinnerColumn, TextColumn)
        from rich.text import Text

        class StepsOnly(ProgressColumn):
            """A column shown for counted steps only; a stage line has just its time."""

            def __init__(self, inner):
                super().__init__()
                self.inner = inner

            def render(self, task):
                return Text("") if task.fields.get("stage") else self.inner.render(task)

        class Seconds(ProgressColumn):
            def render(self, task):
                elapsed = task.finished_time if task.finished else task.elapsed
                return Text(f"{elapsed or 0.0:6.1f} s", style="yellow")

        self._console = Console(file=stream)
        self._bar = Progress(SpinnerColumn(finished_text="[green]✓"),
                             TextColumn("{task.description:<24}"),
                             StepsOnly(BarColumn(bar_width=30)), StepsOnly(MofNCompleteColumn()),
                             Seconds(), console=self._console,
                             redirect_stdout=False, redirect_stderr=False)
        self._lock = threading.Lock()
        self._stage = None
        self._started = False
        self._closed = False
        _ACTIVE.append(self)
        atexit.register(self.close)

    def _index(self, task_id) -> int:
        return [t.id for t in self._bar.tasks].index(task_id)

    def _ensure_started(self) -> None:
        if not self._started:
            self._bar.start()
            self._started = True

    def _finish_stage(self) -> None:
        if self._stage is not None:
            self._bar.update(self._stage, total=1, completed=1)
            self._stage = None

    def __call__(self, message: str) -> None:
        with self._lock:
            if self._closed:
                return
            self._ensure_started()
            self._finish_stage()
            self._stage = self._bar.add_task(message, total=None, stage=True)

    def step(self, description: str, total: Optional[float] = None) -> _RichStep:
        with self._lock:
            self._ensure_started()
            task_id = self._bar.add_task(f"  {description}", total=total)
            return _RichStep(self, task_id, total)

    def close(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
            if self._started:
                self._finish_stage()
                self._bar.stop()


class _PlainStep(Step):
    def __init__(self, reporter: "PlainReporter", description: str, total: Optional[float]):
        self._r, self._desc = reporter, description
        self._total = total if total is not None and total > 0 else None
        self._done = 0.0
        self._tenth = 0          # the last tenth of the total reported
        self._finished = False
        self._t_start = reporter._clock()
        self._r._line(f"{description}: started" + (
            f" ({_count(self._total)})" if self._total is not None else ""))

    def advance(self, n: float = 1.0) -> None:
        self._set(self._done + n)

    def update(self, *, completed=None, total=None, message=None) -> None:
        if message is not None:
            self._desc = message.strip()
        if total is not None:
            self._total = total if total > 0 else None
        if completed is not None:
            self._set(completed)

    def _set(self, done: float) -> None:
        with self._r._lock:
            self._done = max(self._done, float(done))
            if self._total is None:
                return
            tenth = min(10, int(10.0 * self._done / self._total + 1e-9))
            if tenth <= self._tenth or tenth >= 10:
                return           # 100 % is said once, by finish()
            self._tenth = tenth
        self._r._line(f"{self._desc}: {10 * tenth} % ({_count(self._done)}/"
                      f"{_count(self._total)})")

    def finish(self) -> None:
        if self._finished:
            return
        self._finished = True
        took = f"in {self._r._clock() - self._t_start:.1f} s"
        if self._total is None:
            self._r._line(f"{self._desc}: done ({_count(self._done)}) {took}")
        elif self._done >= self._total:
            self._r._line(f"{self._desc}: 100 % ({_count(self._total)}/"
                          f"{_count(self._total)}) {took}")
        else:   # ended early (the total was a limit, not a forecast): say where
            self._r._line(f"{self._desc}: done at {_count(self._done)} of at most "
                          f"{_count(self._total)} {took}")


def _count(x: float) -> str:
    return f"{x:,.0f}" if float(x).is_integer() or abs(x) >= 100 else f"{x:,.1f}"


class PlainReporter:
    """Progress as plain log lines, for output that is not a terminal (a pipe, a log file,
    CI): one line per stage, and for a counted step one line when it starts, one per 10 %
    of its parts and one when it ends. Each line is ``plan-survey: [   3.2 s] text``, the
    time since the run began; nothing is redrawn, no escape codes. Thread-safe."""

    def __init__(self, stream: TextIO = sys.stderr,
                 clock: Optional[Callable[[], float]] = None):
        import time
        self._stream = stream
        self._clock = clock or time.monotonic
        self._t0 = self._clock()
        self._lock = threading.Lock()
        self._closed = False

    def _line(self, text: str) -> None:
        with self._lock:
            if self._closed:
                return
            try:
                self._stream.write(f"plan-survey: [{self._clock() - self._t0:7.1f} s] "
                                   f"{text}\n")
                self._stream.flush()
            except (OSError, ValueError):
                self._closed = True      # the reader went away: stop logging, not the run

    def __call__(self, message: str) -> None:
        self._line(message)

    def step(self, description: str, total: Optional[float] = None) -> _PlainStep:
        return _PlainStep(self, description, total)

    def close(self) -> None:
        with self._lock:
            self._closed = True


def wants_progress(*, quiet: bool = False, json_output: bool = False,
                   stdout: TextIO = sys.stdout, stderr: TextIO = sys.stderr) -> bool:
    """Progress only for a person at a terminal: not with --quiet/--json, not into a pipe."""
    def tty(s) -> bool:
        try:
            return bool(s.isatty())
        except (AttributeError, ValueError):
            return False
    return not (quiet or json_output) and tty(stdout) and tty(stderr)


def wants_log_lines(*, quiet: bool = False, json_output: bool = False,
                    stdout: TextIO = sys.stdout, stderr: TextIO = sys.stderr) -> bool:
    """Plain progress lines on stderr: not quiet, not --json, and not at a terminal (where
    the live display is drawn instead)."""
    return not (quiet or json_output) and not wants_progress(stdout=stdout, stderr=stderr)


def cli_progress(args):
    """The one reporter of a CLI run (created on first use, kept on ``args``): the live
    display at a terminal, plain log lines (:class:`PlainReporter`) on stderr otherwise,
    None with --quiet or --json."""
    quiet, json_output = getattr(args, "quiet", False), getattr(args, "json", False)
    live = wants_progress(quiet=quiet, json_output=json_output)
    if not live and not wants_log_lines(quiet=quiet, json_output=json_output):
        return None
    reporter = getattr(args, "_progress_reporter", None)
    if reporter is None:
        reporter = ProgressReporter(sys.stderr) if live else PlainReporter(sys.stderr)
        setattr(args, "_progress_reporter", reporter)
        _CURRENT.set(reporter)  # the CLI run is one context: inner loops may report too
    return reporter


def close_cli_progress(args) -> None:
    """Stop the CLI's live display (before the summary is printed)."""
    reporter = getattr(args, "_progress_reporter", None)
    if reporter is not None:
        reporter.close()
        if _CURRENT.get() is reporter:
            _CURRENT.set(None)


def close_all() -> None:
    """Stop every live display (before an error line is printed, so it is not overdrawn)."""
    while _ACTIVE:
        _ACTIVE.pop().close()
