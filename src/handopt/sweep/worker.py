"""The task every backend runs in its workers, and the rows of a task whose worker died.

:func:`worker_task` is the one function sent to local loky workers and to Dask workers
alike, so it lives apart from both backends (:mod:`handopt.sweep.backends`,
:mod:`handopt.sweep.dask_backend`), which import it from here.
"""
from __future__ import annotations

import os
import signal
import threading
import time

from handopt.sweep.tasks import evaluate_task, failed_rows

__all__ = ["WORKER_DIED", "worker_init", "worker_task", "hold_for_tests", "dead_rows"]

WORKER_DIED = "WorkerDied: the worker process died while evaluating this design (retried once)"


def worker_init() -> None:
    """Initialiser of local worker processes: Ctrl-C is the parent's business.

    A terminal's Ctrl-C reaches the whole process group; the parent stops dispatching
    and shuts the workers down, so a worker must not die of it (or print a traceback).
    """
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def worker_task(i: int, designs: tuple, keys: tuple, objects: dict, st) -> tuple[int, list[dict]]:
    """Rows of one task (a finger group of designs against the objects ``keys``), tagged
    with its index."""
    # Test-only hook (tests/test_robustness.py): simulate a worker dying on one design.
    if any(os.environ.get("HANDOPT_TEST_KILL_DESIGN") == d.design_id for d in designs):
        os._exit(1)
    hold_for_tests()
    return i, evaluate_task(list(designs), [(k, objects[k]) for k in keys], st)


_TASKS_RUN = [0]


def hold_for_tests() -> None:
    """Test-only hook: with ``HANDOPT_TEST_HOLD_AFTER=n``, every task after the first n
    that this process runs waits (up to 5 min) before it starts, so that a test's signal
    is sure to find the sweep running with n tasks finished."""
    hold = os.environ.get("HANDOPT_TEST_HOLD_AFTER")
    if hold is not None:
        _TASKS_RUN[0] += 1
        if _TASKS_RUN[0] > int(hold):
            time.sleep(300)


def dead_rows(designs, keys, reason: str = WORKER_DIED) -> list[dict]:
    """Failed rows for a task whose worker died twice."""
    return failed_rows(designs, keys, reason)
