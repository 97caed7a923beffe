"""Running a sweep: plan the (design, object) pairs, evaluate in parallel, store, resume."""
from __future__ import annotations

import os
import signal
import sys
import time
from dataclasses import dataclass

from .. import __version__
from .sampling import Design, sample_designs
from .store import ResultStore
from .tasks import ModelSettings, evaluate_rows, resolve_objects, settings_from_config

__all__ = ["SweepSummary", "run_sweep", "Terminated", "estimate_memory"]


class Terminated(Exception):
    """SIGTERM arrived: stop like Ctrl-C, but exit 143."""


@dataclass
class SweepSummary:
    total_pairs: int
    skipped: int
    done: int
    errors: int
    seconds: float
    corrupt_parts: list
    interrupted: str = ""  # "", "SIGINT" or "SIGTERM"


def _task(design: Design, objects: list, st: ModelSettings) -> list[dict]:
    return evaluate_rows(design, objects, st)


def estimate_memory(cfg) -> int:
    """Peak bytes one worker needs for the largest (design, object) evaluation."""
    r = cfg.resolution
    nx = int(round((r.pose_box.x[1] - r.pose_box.x[0]) / r.pose_step)) + 1
    ny = int(round((r.pose_box.y[1] - r.pose_box.y[0]) / r.pose_step)) + 1
    nt = max(1, int(round(2 * 3.141592653589793 / r.angle_step)))
    poses = nx * ny * nt
    cmds = r.commands + 2
    nodes = r.joint_samples ** 3
    # E, E_left, E_right, barrier, caged: ~4.1 float arrays over (commands × poses); the
    # wrench field 3 more; plus per-node kernel scratch and the finger tables.
    return int(8 * cmds * poses * 7.2 + 8 * nodes * 40 + 16 * poses * cmds)


def run_sweep(cfg, out, jobs: int = 1, limit: int | None = None, overwrite: bool = False,
              progress: bool | None = None, backend: str = "loky", log=None) -> SweepSummary:
    """Evaluate every (design, object) pair of ``cfg`` into the results directory ``out``.

    Finished pairs already in ``out`` are skipped (resume). Raises :class:`StoreError`
    for an unusable output; Ctrl-C and SIGTERM stop dispatching and return a summary
    with ``interrupted`` set, every finished part kept on disk.
    """
    log = log or (lambda msg: print(msg, file=sys.stderr))
    t0 = time.perf_counter()
    designs = sample_designs(cfg)
    if limit is not None:
        designs = designs[:limit]
    objects = resolve_objects(cfg)
    st = settings_from_config(cfg)
    manifest = {"config": cfg.canonical(), "config_hash": cfg.hash(), "handopt_version": __version__,
                "seed": cfg.seed, "objects": list(objects), "designs_total": len(sample_designs(cfg))}
    store = ResultStore(out)
    store.open(manifest, overwrite=overwrite)
    old_term = signal.getsignal(signal.SIGTERM)

    def on_term(signum, frame):
        raise Terminated()

    summary = SweepSummary(len(designs) * len(objects), 0, 0, 0, 0.0, [])
    try:
        signal.signal(signal.SIGTERM, on_term)
        done, bad = store.finished()
        summary.corrupt_parts = bad
        for b in bad:
            log(f"handopt: corrupt part file {b} removed; its pairs will be recomputed")
        tasks = []
        for d in designs:
            todo = [(k, s) for k, s in objects.items() if (d.design_id, k) not in done]
            summary.skipped += len(objects) - len(todo)
            if todo:
                tasks.append((d, todo))
        if summary.skipped:
            log(f"handopt: resuming: {summary.skipped} of {summary.total_pairs} pairs already done")
        bar = _progress(sum(len(t[1]) for t in tasks), progress)
        try:
            for rows in _execute(tasks, st, jobs, backend):
                store.write_part(rows)
                summary.done += len(rows)
                summary.errors += sum(1 for r in rows if r["error"])
                if bar is not None:
                    bar.update(len(rows))
        finally:
            if bar is not None:
                bar.close()
    except KeyboardInterrupt:
        summary.interrupted = "SIGINT"
    except Terminated:
        summary.interrupted = "SIGTERM"
    finally:
        signal.signal(signal.SIGTERM, old_term)
        store.close()
    summary.seconds = time.perf_counter() - t0
    return summary


def _progress(total: int, enabled: bool | None):
    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled or total == 0:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="pair", file=sys.stderr, smoothing=0.05)


def _execute(tasks, st, jobs: int, backend: str):
    """Yield each task's rows as it finishes (completion order; results don't depend on it)."""
    if jobs == 1 or len(tasks) <= 1:
        for d, objs in tasks:
            yield _task(d, objs, st)
        return
    from joblib import Parallel, delayed

    n_jobs = jobs if jobs > 0 else (os.cpu_count() or 1)
    par = Parallel(n_jobs=n_jobs, backend=backend, return_as="generator_unordered", batch_size=1,
                   pre_dispatch="2*n_jobs")
    gen = par(delayed(_task)(d, objs, st) for d, objs in tasks)
    try:
        yield from gen
    finally:
        close = getattr(gen, "close", None)
        if close is not None:
            close()

