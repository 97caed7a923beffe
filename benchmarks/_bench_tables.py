"""The kernels' anatomy for ``bench.py``: the finger-table and wrench-set kernel calls a
sweep makes, captured and replayed with fewer boundary iterations, and the table calls'
collision tests alone."""
from __future__ import annotations

import contextlib
import math
import time

import numpy as np
from numba import njit

from handopt.families.serial.kernels.collide import _collide, _live_prefixes, _prepare, _reachable
from handopt.families.serial.kernels.gridgraph import _neighbours

__all__ = ["capturing_kernel_calls", "table_anatomy", "wrench_set_anatomy"]


@njit(error_model="numpy")  # as handopt.jit.kernel compiles, but not cached (benchmark-only)
def _collisions_only(types, d, phi, gvals, w, adms, opens, circ, ell, cap, verts, offs, L, r_link, palm, poses,
                     rowmap, cmd_nodes, cmd_off, out_off, iters, bisect_all):
    """The collision tests of :func:`handopt.families.serial.kernels.freeset.finger_energy_tables` alone, on
    its own arguments: every wanted pose's :func:`_collide` pass. Returns (wanted poses,
    poses touching a reachable node)."""
    k = types.shape[0]
    n = gvals.shape[1]
    N, stride, nodes, segs, reach, total_reach = _prepare(types, d, phi, gvals)
    status = np.zeros((k, N), dtype=np.int8)
    col = np.zeros(N, dtype=np.bool_)
    nb = _neighbours(n, k, N, stride)
    live = _live_prefixes(_reachable(adms, opens, nb, N), k, n, N, stride)
    wanted = 0
    touched = 0
    for p in range(poses.shape[0]):
        if rowmap[:, p].max() < 0:
            continue
        wanted += 1
        far = _collide(types, d, phi, gvals, circ, ell, cap, verts, offs, L, r_link, poses[p, 0], poses[p, 1],
                       math.cos(poses[p, 2]), math.sin(poses[p, 2]), N, stride, segs, reach, total_reach, live,
                       status, col)
        if not far and col.any():
            touched += 1
    return wanted, touched


@contextlib.contextmanager
def capturing_kernel_calls(calls: list, gradient_calls: list | None = None):
    """Record the arguments of every :func:`handopt.families.serial.kernels.freeset.finger_energy_tables`
    call (and, into ``gradient_calls``, every
    :func:`handopt.families.serial.kernels.gradients.finger_gradient_sets` call) the sweep's
    table path (:mod:`handopt.families.serial.tables`) makes meanwhile."""
    import handopt.families.serial.tables as shared

    kernels = {"finger_energy_tables": (shared.finger_energy_tables, calls),
               "finger_gradient_sets": (shared.finger_gradient_sets, gradient_calls)}

    def capture(kernel, into):
        def run(*a):
            into.append(a)
            return kernel(*a)
        return run

    for name, (kernel, into) in kernels.items():
        if into is not None:
            setattr(shared, name, capture(kernel, into))
    try:
        yield calls
    finally:
        for name, (kernel, _) in kernels.items():
            setattr(shared, name, kernel)


def _best_times(jobs: dict, rounds: int) -> dict:
    """The best of ``rounds`` seconds of each job (label → no-argument callable). Single
    runs of these calls vary by ±30 % on a shared VM: the rounds interleave the jobs."""
    best = {label: np.inf for label in jobs}
    for _ in range(rounds):
        for label, run in jobs.items():
            t0 = time.perf_counter()
            run()
            best[label] = min(best[label], time.perf_counter() - t0)
    return best


def _iteration_jobs(kernel, calls, pos: int) -> tuple:
    """((calls' boundary iterations, 5, 1), {iterations → replay of every call with them}):
    ``pos`` is the iterations' position in the kernel's arguments (the last but maybe one)."""
    it = int(calls[0][pos])
    iters = (it, min(5, it), 1)

    def replay(n):
        return lambda: [kernel(*a[:pos], n, *a[pos + 1:]) for a in calls]

    return iters, {n: replay(n) for n in iters}


def table_anatomy(calls, rounds: int = 3) -> dict:
    """Seconds of the captured kernel calls replayed (:func:`capturing_kernel_calls`, so
    exactly the calls a sweep makes): the collision tests alone, and the whole kernel with
    the calls' boundary iterations (30 by default), 5 and 1, each the best of ``rounds``."""
    from handopt.families.serial.kernels.freeset import finger_energy_tables

    counts = [_collisions_only(*a) for a in calls]  # (also compiles it: a benchmark-only function)
    iters, jobs = _iteration_jobs(finger_energy_tables, calls, 20)
    out = {"calls": len(calls), "iters": iters,
           **_best_times({"collisions": lambda: [_collisions_only(*a) for a in calls], **jobs}, rounds)}
    out["wanted"] = sum(c[0] for c in counts)
    out["touched"] = sum(c[1] for c in counts)
    return out


def wrench_set_anatomy(calls, rounds: int = 3) -> dict:
    """Seconds of the captured wrench-set kernel calls replayed with their boundary
    iterations (30 by default), 5 and 1, each the best of ``rounds``: as
    :func:`table_anatomy`, for the kernel of every node's settled gradient at the test
    poses."""
    from handopt.families.serial.kernels.gradients import finger_gradient_sets

    iters, jobs = _iteration_jobs(finger_gradient_sets, calls, 18)
    return {"calls": len(calls), "iters": iters, **_best_times(jobs, rounds)}
