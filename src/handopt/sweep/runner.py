"""Running a sweep: plan the (design, object) pairs, evaluate in parallel, store, resume."""
from __future__ import annotations

import os
import re
import signal
import sys
import threading
import time
from dataclasses import dataclass, field

from handopt import __version__
from handopt.families.registry import in_config, revisions
from handopt.sweep.backends import (
    BackendError,
    death_types,
    isolated_retry,
    parallel_round,
    shutdown_loky,
)
from handopt.sweep.cores import usable_cores
from handopt.sweep.cost import object_orientations
from handopt.sweep.memory import (
    DEFAULT_MAX_MEMORY,
    MemoryLimitError,
    check_memory,
    estimate_memory,
    format_size,
)
from handopt.sweep.planning import plan_tasks
from handopt.sweep.progress import progress_display
from handopt.sweep.sampling import sample_designs
from handopt.sweep.store import ResultStore
from handopt.sweep.tasks import evaluate_task, resolve_objects, settings_from_config

__all__ = ["SweepSummary", "run_sweep", "config_warnings", "Terminated", "SweepError", "MemoryLimitError",
           "BackendError", "DEFAULT_MAX_MEMORY", "plan_tasks"]


class Terminated(BaseException):
    """SIGTERM arrived: stop like Ctrl-C, but exit 143.

    A BaseException, like KeyboardInterrupt, so that no ``except Exception`` on the way
    (an evaluation's error capture, for one) can swallow it.
    """


class SweepError(RuntimeError):
    """A sweep refused before any work (its ``str()`` is one line)."""


@dataclass
class SweepSummary:
    total_pairs: int
    skipped: int
    done: int
    errors: int
    seconds: float
    corrupt_parts: list
    interrupted: str = ""  # "", "SIGINT" or "SIGTERM"
    worker_deaths: int = 0  # tasks whose worker died (each was retried once)
    dead_designs: list = field(default_factory=list)  # design_ids recorded as failed


def _task(designs: tuple, objects: list, st: dict) -> list[dict]:
    return evaluate_task(list(designs), objects, st)


# --------------------------------------------------------------------------- the sweep
class _Signals:
    """SIGINT/SIGTERM during a sweep: the first stops it (exception in the main thread,
    handled by run_sweep); a second one during the clean-up quits at once."""

    def __init__(self, store):
        self.store = store
        self.received = ""
        self.at = 0.0
        self.saved = {}

    def __enter__(self):
        if threading.current_thread() is not threading.main_thread():
            return self  # a library caller's thread: signals are not ours to take
        for sig in (signal.SIGINT, signal.SIGTERM):
            old = signal.getsignal(sig)
            if old is signal.SIG_IGN:
                continue  # e.g. a background job: keep ignoring it (nohup semantics)
            self.saved[sig] = old
            signal.signal(sig, self._handler)
        return self

    def _handler(self, signum, frame):
        name = "SIGINT" if signum == signal.SIGINT else "SIGTERM"
        if self.received:
            if name == self.received and time.monotonic() - self.at < 1.0:
                return  # one signal sent twice (e.g. `timeout` signals its child and its group)
            self.store.close()  # impatient: the lock goes, the parts on disk are complete
            os._exit(130 if name == "SIGINT" else 143)
        self.received = name
        self.at = time.monotonic()
        raise KeyboardInterrupt() if signum == signal.SIGINT else Terminated()

    def __exit__(self, *exc):
        for sig, old in self.saved.items():
            signal.signal(sig, old)
        return False

    def stop_now(self):
        """Re-raise a signal that arrived while a worker death was being handled."""
        if self.received == "SIGINT":
            raise KeyboardInterrupt()
        if self.received == "SIGTERM":
            raise Terminated()


def config_warnings(cfg, objects: dict | None = None) -> list[str]:
    """The one-line warnings of every family in ``cfg`` about it (e.g. a pose step that
    leaves part of the test box without test poses)."""
    objects = resolve_objects(cfg) if objects is None else objects
    return [msg for fam, _ in in_config(cfg) for msg in fam.warnings(cfg, objects)]


def run_sweep(cfg, out, jobs: int = 1, limit: int | None = None, overwrite: bool = False,
              progress: bool | None = None, backend: str = "loky", log=None,
              max_memory: int | None = DEFAULT_MAX_MEMORY, scheduler: str | None = None,
              scheduler_file: str | None = None, client=None, select=None, warn: bool = True) -> SweepSummary:
    """Evaluate every (design, object) pair of ``cfg`` into the results directory ``out``.

    ``select`` maps the config's designs (in order) to those to evaluate, e.g. a design
    list's (:func:`~handopt.sweep.selection.select_designs`); ``limit`` then keeps the
    first ``limit``. Neither changes a row, so a later run without them completes the
    same dataset. Finished pairs already in ``out`` are skipped (resume). ``warn`` logs the
    families' warnings about the config first. ``backend`` is ``"loky"``
    (local worker processes, ``jobs`` of them) or ``"dask"`` (a running Dask cluster:
    ``client``, or ``scheduler`` address / ``scheduler_file`` / ``DASK_SCHEDULER_ADDRESS``).

    Raises :class:`StoreError` for an unusable output, :class:`MemoryLimitError` when the
    resolution needs more than ``max_memory`` bytes per worker (before any work) and
    :class:`BackendError` for an unusable backend. Ctrl-C and SIGTERM stop dispatching
    and return a summary with ``interrupted`` set, every finished part kept on disk. A
    worker that dies has its in-flight tasks retried once, each alone in a worker; a
    task that kills its worker again is recorded as failed rows.
    """
    log = log or (lambda msg: print(msg, file=sys.stderr))
    t0 = time.perf_counter()
    if backend not in ("loky", "dask"):
        raise SweepError(f"unknown backend {backend!r} (loky or dask)")
    designs = sample_designs(cfg)
    n_designs = len(designs)
    if select is not None:
        designs = select(designs)
    if limit is not None:
        designs = designs[:limit]
    objects = resolve_objects(cfg)
    check_memory(cfg, max_memory, objects)
    for msg in config_warnings(cfg, objects) if warn else ():
        log(msg)
    st = settings_from_config(cfg)
    own_client = False
    if backend == "dask" and client is None:
        from handopt.sweep.backends import connect_dask

        scheduler = scheduler or (None if scheduler_file else os.environ.get("DASK_SCHEDULER_ADDRESS") or None)
        if not scheduler and not scheduler_file:
            raise BackendError("the dask backend needs --scheduler tcp://HOST:PORT, --scheduler-file PATH "
                               "or DASK_SCHEDULER_ADDRESS")
        client = connect_dask(scheduler, scheduler_file)
        own_client = True
    manifest = {"config": cfg.canonical(), "config_hash": cfg.hash(), "handopt_version": __version__,
                "seed": cfg.seed, "objects": list(objects), "designs_total": n_designs,
                "model_revision": revisions(cfg)}
    store = ResultStore(out)
    summary = SweepSummary(len(designs) * len(objects), 0, 0, 0, 0.0, [])
    sig = _Signals(store)
    try:
        with sig:
            try:
                store.open(manifest, overwrite=overwrite, log=log)
                done, bad = store.finished()
                summary.corrupt_parts = bad
                for b in bad:
                    log(f"handopt: corrupt part file {b} removed; its pairs will be recomputed")
                if store.foreign_removed:
                    n = len(store.foreign_removed)
                    log(f"handopt: --overwrite: {n} part file{'s' * (n > 1)} of another config removed "
                        f"({', '.join(store.foreign_removed[:3])}{f' and {n - 3} more' if n > 3 else ''})")
                tasks, summary.skipped = plan_tasks(designs, list(objects), done, _slots(jobs, backend, client),
                                                    object_orientations(objects, cfg.resolution.angle_step))
                if summary.skipped:
                    log(f"handopt: resuming: {summary.skipped} of {summary.total_pairs} pairs already done")
                if backend == "loky":
                    jobs = _loky_workers(jobs, len(tasks), estimate_memory(cfg, objects), log)
                if backend == "loky" and tasks:
                    _compile_first(cfg, objects, log, jobs)
                bar = progress_display(tasks, objects, cfg.resolution.angle_step, progress, log)
                rows_iter = _execute(tasks, objects, st, jobs, backend, client, log, summary, sig)
                try:
                    for rows in rows_iter:
                        store.write_part(rows)
                        summary.done += len(rows)
                        summary.errors += sum(1 for r in rows if r["error"])
                        if bar is not None:
                            bar.advance(rows)
                finally:
                    rows_iter.close()
                    if bar is not None:
                        bar.close()
                if backend == "loky":
                    # while the handlers still hold: a signal during the shutdown is an
                    # interrupt like any other, and none can find live workers after it
                    shutdown_loky(kill=False)
            except KeyboardInterrupt:
                summary.interrupted = "SIGINT"
            except Terminated:
                summary.interrupted = "SIGTERM"
            finally:
                if backend == "loky":
                    shutdown_loky()  # interrupted or failed too: no worker outlives the sweep
                if own_client:
                    _close_client(client)
                store.close()
    except Exception as exc:
        if backend == "dask" and _from_dask(exc):
            raise BackendError(f"the dask cluster failed ({type(exc).__name__}: {' '.join(str(exc).split())}); "
                               f"finished parts are kept, re-run the same command to resume") from None
        raise
    summary.seconds = time.perf_counter() - t0
    return summary


def _compile_first(cfg, objects: dict, log, jobs: int) -> None:
    """Compile the kernels in this process when numba's cache lacks them (a first run),
    saying so: the workers then load them instead of each compiling them, and the
    progress display's rate and time left are the work's, not the compile's. With more
    than one job on more than one core, up to ``min(jobs, cores) - 1`` helper processes
    run the families' head starts meanwhile
    (:meth:`~handopt.families.base.Family.head_starts`)."""
    cold = [fam for fam, _ in in_config(cfg) if not fam.kernels_cached()]
    if not cold:
        return
    log("handopt: compiling kernels (first run only, about 1–2 min)")
    t0 = time.perf_counter()
    starts = [h for fam in cold for h in fam.head_starts()][:max(0, min(jobs, usable_cores()) - 1)]
    pool = None
    if starts:
        from joblib.externals.loky import ProcessPoolExecutor

        pool = ProcessPoolExecutor(max_workers=len(starts))
        for h in starts:
            pool.submit(h)  # a failed head start only saves nothing: the warm-up compiles it all
    try:
        for fam in cold:
            fam.warm_up(cfg, objects)
    except BaseException:  # interrupted: stop the helpers too
        if pool is not None:
            pool.shutdown(wait=True, kill_workers=True)
        raise
    if pool is not None:
        pool.shutdown(wait=True)  # the head starts finish (they are short by then)
    log(f"handopt: kernels compiled in {time.perf_counter() - t0:.0f} s")


def _from_dask(exc) -> bool:
    import concurrent.futures

    mod = type(exc).__module__ or ""
    return mod.startswith(("distributed", "dask", "tornado")) or isinstance(
        exc, (concurrent.futures.CancelledError, concurrent.futures.TimeoutError, TimeoutError))


def _close_client(client) -> None:
    import warnings

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            client.close(timeout=10)
    except Exception:  # pragma: no cover - a dead scheduler: nothing to close
        pass


def _death_reason(exc) -> str:
    m = re.search(r"exit codes? of the workers? (?:are|is) \{([^}]*)\}", str(exc))
    if m:
        return f"exit code {m.group(1)}"
    text = " ".join(str(exc).split())
    return text[:160] if text else type(exc).__name__


def _loky_workers(jobs: int, n_tasks: int, per_worker: int, log) -> int:
    """Local workers to start: ``jobs`` (-1: a core each), but no more than there are
    tasks (an idle worker still costs its start-up and memory); more than the cores are
    started as asked, with a warning."""
    cores = usable_cores()
    n = max(1, min(jobs if jobs > 0 else cores, n_tasks))
    if n > cores:
        log(f"handopt: -j {jobs} starts {n} worker processes on {cores} cores: they share the cores, so "
            f"the sweep is no faster than with -j {cores}, and each holds up to about {format_size(per_worker)}")
    return n


def _slots(jobs: int, backend: str, client) -> int:
    """How many tasks run at once: ``jobs`` loky workers (-1: a core each), or the Dask
    cluster's threads (at least 1, for a cluster still waiting for its workers)."""
    if backend == "dask":
        return max(1, sum(client.nthreads().values()))
    return jobs if jobs > 0 else usable_cores()


def _execute(tasks, objects, st, jobs: int, backend: str, client, log, summary, sig):
    """Yield each task's rows as it finishes (completion order; results don't depend on it)."""
    if backend == "loky" and (jobs == 1 or len(tasks) <= 1):
        for ds, keys in tasks:
            yield _task(ds, [(k, objects[k]) for k in keys], st)
        return
    deaths = death_types()
    slots = _slots(jobs, backend, client)
    if backend == "dask":
        from handopt.sweep.backends import share_dask

        st, objects = share_dask(client, st, objects)

    def on_death(i):
        ds, keys = tasks[i]
        summary.dead_designs.extend(d.design_id for d in ds)
        log(f"handopt: the worker died again on design{'s' if len(ds) > 1 else ''} "
            f"{', '.join(d.design_id for d in ds)} ({ds[0].topology}); "
            f"its {len(ds) * len(keys)} pairs are recorded as failed")

    pending = list(range(len(tasks)))
    while pending:
        dispatched, finished = [], set()
        gen = parallel_round(pending, tasks, objects, st, jobs, backend, client, dispatched)
        try:
            for i, rows in gen:
                finished.add(i)
                yield rows
            return
        except deaths as exc:
            sig.stop_now()  # a group-wide SIGTERM kills the workers too: that is no crash
            inflight = [i for i in dict.fromkeys(dispatched) if i not in finished]
            later = [i for i in pending if i not in finished and i not in set(inflight)]
            summary.worker_deaths += 1
            log(f"handopt: a worker process died ({_death_reason(exc)}); retrying the {len(inflight)} "
                f"task(s) in flight, each alone in a worker")
        finally:
            gen.close()
        for _, rows in isolated_retry(inflight, tasks, objects, st, slots, backend, client, on_death):
            yield rows
        pending = later
