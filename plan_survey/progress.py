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
passes when stdout and stderr are terminals) draws a live bar on stderr. ``--quiet``,
``--json`` or output that is not a terminal get ``None``: nothing is drawn and stdout stays
clean. ``track`` is cheap when ``progress`` is None, so inner loops may call it freely.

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


def wants_progress(*, quiet: bool = False, json_output: bool = False,
                   stdout: TextIO = sys.stdout, stderr: TextIO = sys.stderr) -> bool:
    """Progress only for a person at a terminal: not with --quiet/--json, not into a pipe."""
    def tty(s) -> bool:
        try:
            return bool(s.isatty())
        except (AttributeError, ValueError):
            return False
    return not (quiet or json_output) and tty(stdout) and tty(stderr)


def cli_progress(args) -> Optional[ProgressReporter]:
    """The one reporter of a CLI run (created on first use, kept on ``args``), or None."""
    if not wants_progress(quiet=getattr(args, "quiet", False),
                          json_output=getattr(args, "json", False)):
        return None
    reporter = getattr(args, "_progress_reporter", None)
    if reporter is None:
        reporter = ProgressReporter(sys.stderr)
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
