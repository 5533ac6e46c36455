"""Run independent pure tasks on Dask (``dask.distributed``) and gather them in order.

The only place the package touches Dask. ``scheduler`` is the address of a running
scheduler (``tcp://host:8786``: the same code on any cluster); without one a
``LocalCluster`` is started on this machine (``workers`` processes of one thread each, by
default one per core) and closed afterwards. Results come back in the order of the inputs,
whatever the order the workers finish in, so a caller's result does not depend on the
number of workers. Progress: one step of ``total = len(tasks)``, advanced as tasks finish.
"""
from __future__ import annotations

import logging
import os
import uuid
import warnings
from contextlib import contextmanager
from typing import Any, Callable, Optional, Sequence

from ..errors import InputError, PlanSurveyError
from ..progress import Progress, track

#: how long a client waits for a given scheduler before the address is called unreachable
CONNECT_TIMEOUT_S = 5.0
#: how long a given scheduler may go without a worker before the plan is refused
WORKER_WAIT_S = 30.0


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


@contextmanager
def dask_client(scheduler: Optional[str] = None, workers: Optional[int] = None,
                processes: bool = True):
    """A ``distributed.Client``: connected to ``scheduler``, or to a new ``LocalCluster``
    of ``workers`` workers (closed on exit). A bad or unreachable address is an
    :class:`InputError` naming ``scheduler``."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover - the [dask] extra is part of [test]
        raise InputError("scheduler", "tiling needs dask.distributed: pip install "
                                      "'plan-survey[dask]'") from None
    if workers is not None and workers < 1:
        raise InputError("workers", f"need at least one worker, got {workers}")
    cluster = None
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
        except Exception as exc:  # OSError, TimeoutError, ValueError (malformed address)
            reason = " ".join(str(exc).split()) or type(exc).__name__
            raise InputError("scheduler", f"cannot connect to the Dask scheduler at "
                                          f"'{scheduler}': {reason[:160]}") from None
        try:
            client.wait_for_workers(1, timeout=WORKER_WAIT_S)
        except Exception:   # TimeoutError
            client.close()
            raise InputError("scheduler", f"the Dask scheduler at '{scheduler}' has no "
                                          f"workers (waited {WORKER_WAIT_S:g} s)") from None
    else:
        with warnings.catch_warnings():
            # no dashboard; the scheduler's small HTTP server (health checks, on the
            # scheduler's loopback host) takes another port when 8787 is taken: not news
            warnings.filterwarnings("ignore", message="Port .* is already in use",
                                    category=UserWarning)
            cluster = LocalCluster(n_workers=workers or default_workers(),
                                   threads_per_worker=1, processes=processes,
                                   protocol="tcp://", host="127.0.0.1",   # loopback only
                                   dashboard_address=None, silence_logs=logging.CRITICAL)
        client = Client(cluster, set_as_default=False)
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def map_in_order(fn: Callable, tasks: Sequence[tuple], *, client,
                 progress: Progress = None, description: str = "tasks") -> list[Any]:
    """``[fn(*args) for args in tasks]`` computed as Dask tasks on ``client``, returned in
    the order of ``tasks``. A task's exception is raised here (the first in task order)."""
    from distributed import as_completed

    token = uuid.uuid4().hex[:12]
    name = "-".join(description.split())
    futures = [client.submit(fn, *args, key=f"plan-survey-{name}-{k}-{token}",
                             pure=False) for k, args in enumerate(tasks)]
    try:
        with track(progress, description, total=len(futures)) as step:
            for _ in as_completed(futures, loop=client.loop):
                step.advance()
        results = []
        for k, f in enumerate(futures):
            try:
                results.append(f.result())
            except PlanSurveyError:
                raise      # the planner's own error (bad input, not certified): as itself
            except Exception as exc:   # the cluster's: a worker lost, a module missing there
                reason = " ".join(str(exc).split()) or type(exc).__name__
                raise PlanSurveyError(f"Dask task {description} {k} failed: "
                                      f"{type(exc).__name__}: {reason[:200]}") from exc
        return results
    finally:
        for f in futures:
            f.release()
