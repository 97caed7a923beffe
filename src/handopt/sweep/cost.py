"""Relative cost of (design, object) pairs: the unit the sweep's progress display counts.

A sweep runs its longest tasks first, and pairs differ in cost by two orders of magnitude
(a three-joint serial finger on a 24-orientation object against a one-joint finger on a
disk). A bar that counts pairs would predict the finish far too late for most of the
run, so the display (:mod:`handopt.sweep.progress`) counts these units instead: each
family's :meth:`~handopt.families.base.Family.pair_cost`, in one unit (about 3.3 ms,
an R pair on one orientation). The estimate also orders a sweep's tasks longest first
(:func:`handopt.sweep.runner.plan_tasks`); no result depends on it.
"""
from __future__ import annotations

from handopt.families.registry import get
from handopt.objects.orientations import orientations

__all__ = ["FITTED_ORIENTATIONS", "pair_cost", "task_cost", "object_orientations"]

#: Orientations assumed for an object whose own count is not given: the mean of T1–T10
#: on the default 15° grid.
FITTED_ORIENTATIONS = 10.4


def pair_cost(design, n_orientations: float, group_size: int = 1) -> float:
    """Relative cost of one (design, object) pair (dimensionless, R on a disk = 1): its
    family's estimate for an object of ``n_orientations`` pose-grid orientations, the
    task shared by ``group_size`` designs."""
    return get(design.family).pair_cost(design, n_orientations, group_size)


def task_cost(designs, keys, counts: dict | None = None) -> float:
    """Estimated cost of a sweep task: every pair of ``designs`` × object ``keys``.

    ``counts`` maps an object key to its orientations on the pose grid
    (:func:`object_orientations`); an object not in it counts :data:`FITTED_ORIENTATIONS`.
    """
    counts = counts or {}
    return sum(pair_cost(d, counts.get(k, FITTED_ORIENTATIONS), len(designs)) for d in designs for k in keys)


def object_orientations(objects: dict, angle_step: float) -> dict:
    """Object key → its orientations on the pose grid of θ step ``angle_step``."""
    return {k: orientations(getattr(s, "symmetry_order", 1), angle_step) for k, s in objects.items()}
