"""The task every backend runs in its workers, and the rows of a task whose worker died.

:func:`worker_task` is the one function sent to local loky workers and to Dask workers
alike, so it lives apart from both backends (:mod:`handopt.sweep.backends`,
:mod:`handopt.sweep.dask_backend`), which import it from here.
"""
from __future__ import annotations

import signal
import threading

from handopt.sweep.tasks import evaluate_task, failed_rows

__all__ = ["WORKER_DIED", "worker_init", "worker_task", "dead_rows"]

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
    return i, evaluate_task(list(designs), [(k, objects[k]) for k in keys], st)


def dead_rows(designs, keys, reason: str = WORKER_DIED) -> list[dict]:
    """Failed rows for a task whose worker died twice."""
    return failed_rows(designs, keys, reason)
