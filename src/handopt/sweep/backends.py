"""Where a sweep's tasks run: in-process, local loky workers, or a Dask cluster (§8).

Every backend runs the same function, :func:`worker_task`, on the same inputs, so the
rows do not depend on the backend, the number of workers or the completion order.

A worker that dies mid-task (killed, out of memory, a segfault in compiled code) breaks
the whole joblib call, and joblib cannot say which task was the culprit. The runner
therefore retries every task that was in flight at the time *in isolation* (one task per
worker process, or per Dask future), so a second death names its task exactly; such a
task is then recorded as failed rows (see :func:`dead_rows`).

The Dask side lives in :mod:`handopt.sweep.dask_backend` and the task itself in
:mod:`handopt.sweep.worker`; the names callers need are importable from here.
"""
from __future__ import annotations

import collections
import warnings
from concurrent.futures import FIRST_COMPLETED, wait

from handopt.sweep.cores import usable_cores
from handopt.sweep.dask_backend import (
    DASK_MISSING,
    BackendError,
    WorkerLost,
    _dask_backend,
    _dask_futures_round,
    _dask_threads,
    _DaskWatch,
    _retry_dask,
    connect_dask,
    share_dask,
)
from handopt.sweep.worker import dead_rows, worker_init, worker_task

__all__ = ["BackendError", "DASK_MISSING", "worker_task", "dead_rows", "death_types",
           "connect_dask", "share_dask", "parallel_round", "isolated_retry", "shutdown_loky"]


def death_types() -> tuple:
    """Exception types meaning "a worker process died" for the installed backends."""
    from joblib.externals.loky.process_executor import TerminatedWorkerError

    types = [TerminatedWorkerError, WorkerLost]
    try:
        from distributed.scheduler import KilledWorker
    except ImportError:
        pass
    else:
        types.append(KilledWorker)
    return tuple(types)


# --------------------------------------------------------------------------- one round
def parallel_round(idxs, tasks, objects, st, jobs: int, backend: str, client, dispatched: list):
    """Yield ``(i, rows)`` for the tasks ``idxs`` through joblib, in completion order.

    ``dispatched`` collects the indices joblib has pulled from the task iterator, so that
    after a worker death the runner knows which tasks were in flight. For the dask
    backend ``objects`` and ``st`` are the futures of :func:`share_dask`.
    """
    from joblib import Parallel, delayed, parallel_config

    def calls():
        for i in idxs:
            d, keys = tasks[i]
            dispatched.append(i)
            yield delayed(worker_task)(i, d, keys, objects, st)

    if backend == "dask":
        threads = _dask_threads(client)
        if threads < 2:
            # joblib runs a one-thread "cluster" in this very process: use futures instead
            yield from _dask_futures_round(idxs, tasks, objects, st, client, dispatched)
            return
        cfg = parallel_config(backend=_dask_backend(client))
        n_jobs = -1
    else:
        cfg = parallel_config(backend="loky", initializer=worker_init)
        n_jobs = jobs if jobs > 0 else usable_cores()
    # An interrupted round has in-flight tasks by design: joblib need not say so.
    warnings.filterwarnings("ignore", message=r".*(have been cancelled|executed +but not used)",
                            category=UserWarning, module=r"joblib\.")
    watch = None
    with cfg:
        par = Parallel(n_jobs=n_jobs, return_as="generator_unordered", batch_size=1,
                       pre_dispatch="2*n_jobs")
        gen = par(calls())
        try:
            if backend == "dask":
                watch = _DaskWatch(client, par)
            yield from gen
        finally:
            if watch is not None:
                watch.stop()
            gen.close()


# --------------------------------------------------------------------------- isolated retry
def isolated_retry(idxs, tasks, objects, st, slots: int, backend: str, client, on_death):
    """Yield ``(i, rows)`` for ``idxs``, each task alone in its worker.

    A task whose worker dies gives :func:`dead_rows` (and ``on_death(i)`` is called).
    """
    if backend == "dask":
        yield from _retry_dask(idxs, tasks, objects, st, client, on_death)
    else:
        yield from _retry_loky(idxs, tasks, objects, st, max(1, slots), on_death)


def _retry_loky(idxs, tasks, objects, st, slots, on_death):
    from joblib.externals.loky import ProcessPoolExecutor
    from joblib.externals.loky.process_executor import BrokenProcessPool

    queue = collections.deque(idxs)
    pools = [None] * slots
    running = {}  # future -> (slot, i)
    try:
        while queue or running:
            busy = {s for s, _ in running.values()}
            for s in range(slots):
                if queue and s not in busy:
                    if pools[s] is None:
                        pools[s] = ProcessPoolExecutor(max_workers=1, initializer=worker_init)
                    i = queue.popleft()
                    running[pools[s].submit(worker_task, i, *tasks[i], objects, st)] = (s, i)
            finished, _ = wait(list(running), timeout=0.5, return_when=FIRST_COMPLETED)
            for f in finished:
                s, i = running.pop(f)
                try:
                    yield f.result()
                except BrokenProcessPool:
                    pools[s].shutdown(wait=True, kill_workers=True)
                    pools[s] = None
                    on_death(i)
                    yield i, dead_rows(*tasks[i])
    finally:
        for p in pools:
            if p is not None:
                p.shutdown(wait=True, kill_workers=True)


def shutdown_loky(kill: bool = True) -> None:
    """Join loky's reusable workers, if any: killed (after an interrupt or an error), or
    with ``kill=False`` (every task done) told to exit, so that none is stopped while it
    releases loky's semaphores (a killed one can leave the resource tracker warning of a
    "leaked semlock" at exit)."""
    try:
        from joblib.externals.loky import reusable_executor
    except ImportError:  # pragma: no cover
        return
    ex = getattr(reusable_executor, "_executor", None)
    if ex is not None:
        try:
            ex.shutdown(wait=True, kill_workers=kill)
        except Exception:  # pragma: no cover - already broken: nothing left to stop
            pass
