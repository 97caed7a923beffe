"""Running a sweep: plan the (design, object) pairs, evaluate in parallel, store, resume."""
from __future__ import annotations

import heapq
import math
import os
import re
import signal
import sys
import threading
import time
from dataclasses import dataclass, field

from handopt import __version__
from handopt.sweep.backends import BackendError, death_types, hold_for_tests, isolated_retry, parallel_round, shutdown_loky
from handopt.families.serial.grids import orientations
from handopt.sweep.cost import object_orientations, task_cost
from handopt.sweep.progress import progress_display
from handopt.sweep.sampling import sample_designs
from handopt.sweep.store import ResultStore
from handopt.sweep.tasks import (ModelSettings, evaluate_group_rows, finger_groups, model_revisions, resolve_objects,
                    settings_from_config)

__all__ = ["SweepSummary", "run_sweep", "Terminated", "SweepError", "MemoryLimitError",
           "BackendError", "estimate_memory", "parse_size", "format_size", "DEFAULT_MAX_MEMORY"]

DEFAULT_MAX_MEMORY = 4 * 2**30  # bytes per worker
_BASELINE = 256 * 2**20  # an idle worker: interpreter, numpy, scipy, numba and the kernels


class Terminated(BaseException):
    """SIGTERM arrived: stop like Ctrl-C, but exit 143.

    A BaseException, like KeyboardInterrupt, so that no ``except Exception`` on the way
    (an evaluation's error capture, for one) can swallow it.
    """


class SweepError(RuntimeError):
    """A sweep refused before any work (its ``str()`` is one line)."""


class MemoryLimitError(SweepError):
    """The resolution needs more memory per worker than allowed."""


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


def _task(designs: tuple, objects: list, st: ModelSettings) -> list[dict]:
    hold_for_tests()
    return evaluate_group_rows(list(designs), objects, st)


#: A sweep with fewer fractal designs to run than this many per worker gives each of their
#: pairs its own task. A design's task costs by its depth (a depth-4 one some twenty times a
#: depth-1 one), so with one task per design the last deep one runs alone while the other
#: workers idle (``configs/fractal.yaml`` with ``-j 2``, before the solver was compiled:
#: 38 s of 49 s on one depth-4 task).
#: With this many or more, or with one worker (nothing to balance), per-design tasks do as
#: well, and splitting them would multiply the part files by the object count (every
#: finished task writes one, and a resume reads every one).
FRACTAL_SPLIT_PER_WORKER = 8


def plan_tasks(designs: list, keys: list, done: set, jobs: int = 1,
               orientation_counts: dict | None = None) -> tuple[list, int]:
    """Tasks ``(designs, object keys)`` for the pairs not in ``done``, and the skip count.

    A serial task is a finger group (designs differing only in palm width), so its finger
    tables are computed once; a group whose designs need different objects (a run cut by
    ``--limit``, say) is split into one task per design. A fractal task is one design, or
    one (design, object) pair when ``jobs`` > 1 and fewer than
    :data:`FRACTAL_SPLIT_PER_WORKER` × ``jobs`` fractal designs are left to run.

    Tasks come longest first: the short ones fill the workers at the end, and the progress
    rate seen early is the slow part's. Serial tasks keep their order by joint count (a
    stable sort), fractal ones are ordered by depth, and the two are merged by estimated
    cost (:func:`~handopt.sweep.cost.task_cost`; ``orientation_counts`` maps an object key
    to its orientations on the pose grid). Results do not depend on any of it.
    """
    serial, fractal, skipped = [], [], 0
    for group in finger_groups(designs):
        todo = [(d, tuple(k for k in keys if (d.design_id, k) not in done)) for d in group]
        skipped += sum(len(keys) - len(t) for _, t in todo)
        todo = [(d, t) for d, t in todo if t]
        if not todo:
            continue
        if group[0].family != "serial":
            fractal.extend(todo)  # finger_groups keeps a fractal design alone
        elif len({t for _, t in todo}) == 1:
            serial.append((tuple(d for d, _ in todo), todo[0][1]))
        else:
            serial.extend(((d,), t) for d, t in todo)
    serial.sort(key=lambda t: -len(t[0][0].topology))
    return _merge_longest_first(serial, _fractal_tasks(fractal, jobs), orientation_counts), skipped


def _fractal_tasks(todo: list, jobs: int) -> list:
    """Tasks of the fractal ``(design, object keys)`` to run, one per design or per pair."""
    if jobs <= 1 or len(todo) >= FRACTAL_SPLIT_PER_WORKER * jobs:
        return [((d,), t) for d, t in todo]
    return [((d,), (k,)) for d, t in todo for k in t]


def _merge_longest_first(serial: list, fractal: list, orientation_counts: dict | None) -> list:
    """The two task lists merged by estimated cost, highest first, each in its own order
    (the fractal one first sorted by cost, stably); a tie goes to the serial task."""
    if not fractal:
        return serial
    cost = lambda t: -task_cost(t[0], t[1], orientation_counts)  # noqa: E731
    fractal = sorted(fractal, key=cost)
    return list(heapq.merge(serial, fractal, key=cost))


# --------------------------------------------------------------------------- memory
_SIZE = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([kKmMgGtT]?)(i?)([bB]?)\s*$")


def parse_size(text) -> int | None:
    """Bytes of a size such as ``2GiB``, ``512 MiB``, ``4G`` (binary), ``1.5GB`` (decimal),
    ``1000000``; ``none``/``off`` for no limit. Raises ValueError."""
    s = str(text).strip()
    if s.lower() in ("none", "off", "unlimited"):
        return None
    m = _SIZE.match(s)
    if not m:
        raise ValueError(f"expected a size such as 2GiB, 512MiB or 'none', got {s!r}")
    num, unit, binary, b = m.groups()
    power = "kmgt".find(unit.lower()) + 1 if unit else 0
    if binary and not unit:
        raise ValueError(f"expected a size such as 2GiB, 512MiB or 'none', got {s!r}")
    base = 1000 if (unit and b and not binary) else 1024  # GB decimal; G, GiB binary
    value = float(num) * base ** power
    if not math.isfinite(value) or value < 1:
        raise ValueError(f"expected a positive size, got {s!r}")
    return int(value)


def format_size(n: float) -> str:
    if not math.isfinite(n):
        return "an unbounded amount"
    for unit, p in (("TiB", 4), ("GiB", 3), ("MiB", 2), ("KiB", 1)):
        if n >= 1024 ** p:
            return f"{n / 1024 ** p:.3g} {unit}"
    return f"{int(n)} B"


def _serial_grid(cfg, objects=None) -> tuple[float, float]:
    """(commands + 2, poses) of the largest serial evaluation, as floats (may be huge)."""
    r = cfg.resolution
    nx = round((r.pose_box.x[1] - r.pose_box.x[0]) / r.pose_step) + 1
    ny = round((r.pose_box.y[1] - r.pose_box.y[0]) / r.pose_step) + 1
    orders = [getattr(s, "symmetry_order", 1) for s in objects.values()] if objects else [1]
    nt = 1.0
    for k in orders:  # a circle has one orientation; order k covers 2π/k
        if k:
            nt = max(nt, float(orientations(k, r.angle_step))
                     if math.isfinite(2 * math.pi / k / r.angle_step) else math.inf)
    return float(r.commands + 2), float(nx) * float(ny) * nt


def orientation_warnings(cfg, objects: dict) -> list[str]:
    """Warnings for objects whose θ grid is degenerate for the serial family.

    The grid has ``round(period / angle_step)`` orientations per symmetry period
    (DESIGN.md §4). With one or two, the central difference in θ reaches the same
    orientation on both sides, so every torque is 0, W(q) is flat and every ball radius is
    0: the object scores 0 whatever the hand. Circles have no θ axis and are fine.
    """
    if cfg.families.serial is None:
        return []
    step = cfg.resolution.angle_step
    hit = []  # (key, symmetry order, orientations)
    for key, shape in objects.items():
        k = getattr(shape, "symmetry_order", 1)
        nt = orientations(k, step) if k else 3
        if nt <= 2:
            hit.append((key, k, nt))
    if not hit:
        return []
    names = ", ".join(f"{key} ({k}-fold: {nt})" for key, k, nt in hit)
    need = math.degrees(2 * math.pi / max(k for _, k, _ in hit) / 3)
    return [f"handopt: warning: angle_step {math.degrees(step):g} deg gives too few orientations per "
            f"symmetry period for {names}; there the θ central difference vanishes, every torque is 0 "
            f"and the object scores 0 for every hand. angle_step {need:g} deg or less gives three."]


def estimate_memory(cfg, objects=None) -> int:
    """Peak bytes one worker needs for the largest (design, object) evaluation.

    A serial evaluation holds about 12 float64 arrays over (commands + 2) × poses at its
    peak -- the finger and hand energies, the wrench field (3 components) and its
    gradients, the escape barrier and temporaries -- measured at 96 bytes per
    (command, pose) at three resolutions; poses = nx·ny·nθ for the least symmetric
    object (nθ = 2π / angle_step for an asymmetric one). Plus the per-node finger
    tables (joint_samples³ nodes) and an idle worker's own footprint. Fractal
    evaluations are small (a few poses at a time).
    """
    total = float(_BASELINE)
    if cfg.families.serial is not None:
        cmds, poses = _serial_grid(cfg, objects)
        nodes = float(cfg.resolution.joint_samples) ** 3
        total += 8.0 * 12 * cmds * poses + 8.0 * 40 * nodes
    return int(min(total, 2.0 ** 62))


def check_memory(cfg, limit: int | None, objects=None) -> int:
    est = estimate_memory(cfg, objects)
    if limit is not None and est > limit:
        cmds, poses = _serial_grid(cfg, objects)
        shown = f"{poses:,.0f}" if poses < 1e15 else f"{poses:.3g}"
        raise MemoryLimitError(
            f"the resolution needs about {format_size(est)} per worker (one serial evaluation: "
            f"{cmds:.0f} commands x {shown} poses), over the limit of {format_size(limit)}; "
            f"coarsen pose_step, angle_step or commands, or raise --max-memory (HANDOPT_MAX_MEMORY)")
    return est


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


def run_sweep(cfg, out, jobs: int = 1, limit: int | None = None, overwrite: bool = False,
              progress: bool | None = None, backend: str = "loky", log=None,
              max_memory: int | None = DEFAULT_MAX_MEMORY, scheduler: str | None = None,
              scheduler_file: str | None = None, client=None, select=None) -> SweepSummary:
    """Evaluate every (design, object) pair of ``cfg`` into the results directory ``out``.

    ``select`` maps the config's designs (in order) to those to evaluate, e.g. a design
    list's (:func:`~handopt.sweep.selection.select_designs`); ``limit`` then keeps the
    first ``limit``. Neither changes a row, so a later run without them completes the
    same dataset. Finished pairs already in ``out`` are skipped (resume). ``backend`` is ``"loky"``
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
    for msg in orientation_warnings(cfg, objects):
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
                "model_revision": model_revisions(cfg)}
    store = ResultStore(out)
    summary = SweepSummary(len(designs) * len(objects), 0, 0, 0, 0.0, [])
    sig = _Signals(store)
    clean = False
    try:
        with sig:
            try:
                store.open(manifest, overwrite=overwrite)
                done, bad = store.finished()
                summary.corrupt_parts = bad
                for b in bad:
                    log(f"handopt: corrupt part file {b} removed; its pairs will be recomputed")
                tasks, summary.skipped = plan_tasks(designs, list(objects), done, _slots(jobs, backend, client),
                                                    object_orientations(objects, cfg.resolution.angle_step))
                if summary.skipped:
                    log(f"handopt: resuming: {summary.skipped} of {summary.total_pairs} pairs already done")
                if backend == "loky":
                    jobs = _loky_workers(jobs, len(tasks), estimate_memory(cfg, objects), log)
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
                clean = True
            except KeyboardInterrupt:
                summary.interrupted = "SIGINT"
            except Terminated:
                summary.interrupted = "SIGTERM"
            finally:
                if not clean and backend == "loky":
                    shutdown_loky()  # interrupted or failed: no worker outlives the sweep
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
    cores = os.cpu_count() or 1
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
    return jobs if jobs > 0 else (os.cpu_count() or 1)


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
