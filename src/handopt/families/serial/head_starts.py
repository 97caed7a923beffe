"""Compiles of the serial kernels that another process can do while a first run's
warm-up (:meth:`SerialFamily.warm_up`) compiles the rest.

The warm-up reaches the kernels in pipeline order: the finger energy tables, the wrench
sets, then caging and motion, then the scores. The last two share no callee with the
first two, so a second process that compiles them by their signatures meanwhile puts
them in numba's cache before the warm-up gets there, and the warm-up loads them instead.
The wrench sets' kernel shares most of its callees with the tables': compiled apart on
two cores it took the helper longer than the warm-up took to reach it.

A head start only saves time: a signature here that no longer matches its call site
compiles a kernel nobody uses, and the warm-up compiles the right one itself
(``tests/test_first_run.py`` checks that they match).

Each function takes no arguments, so that it can be sent to any worker process.
"""
from __future__ import annotations

__all__ = ["HEAD_STARTS", "compile_motion_and_scores"]


def compile_motion_and_scores() -> None:
    """The caging and motion kernels of the manipulation metrics, then ``score_sets``."""
    from numba import types as t

    from handopt.families.serial.kernels.motion import caged_and_rest_states, scc_windings, walk_ends

    i1, b1, f2 = t.int64[::1], t.boolean[::1], t.float64[:, ::1]
    caged_and_rest_states.compile((f2, b1, t.int64, t.int64, t.int64, i1, t.float64, t.float64))
    walk_ends.compile((f2, t.int64, t.int64, t.int64, i1, t.float64))
    scc_windings.compile((t.int64, i1, i1, i1, i1, t.int64))
    # imported only now: importing it compiles the typed hull kernels, which by then the
    # warm-up has put in the cache
    from handopt.families.serial.kernels.scoring import score_sets

    score_sets.compile((b1, f2, i1, t.int64[:, ::1], f2, i1, t.int64[:, ::1], t.boolean[:, ::1], t.int64,
                        t.float64, t.boolean))


#: What a second process should compile while the warm-up runs.
HEAD_STARTS = (compile_motion_and_scores,)
