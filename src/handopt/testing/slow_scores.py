"""The straightforward scoring of a complete serial evaluation: the fast path's oracle.

:func:`slow_scores` takes an :class:`~handopt.families.serial.evaluate.Evaluation`
(wrenches and barriers at every pose, as ``field_for`` gives) and computes the §6
metrics pose by pose with qhull, as docs/model.md §6 states them: the wrench set's hull
from the explicit set of all node-pair sums. The sweep's scoring
(:func:`handopt.families.serial.scoring.field_scores`) must equal it to 1e-12
(tests/test_fastscore.py, tests/test_shared_tables.py).
"""
from __future__ import annotations

import numpy as np

from handopt.families.serial.ball import ball_radius
from handopt.families.serial.evaluate import Evaluation, invalid_scores
from handopt.families.serial.metrics import aggregate
from handopt.families.serial.minkowski import explicit_minkowski_radius

__all__ = ["slow_scores"]


def _origin_in_box(W: np.ndarray, use: np.ndarray) -> np.ndarray:
    """Per pose, whether the origin is strictly inside the bounding box of the wrenches
    of the commands in ``use`` (C, P) — a necessary condition for a non-zero radius."""
    D = W.shape[-1]
    ok = use & ~np.isnan(W).any(axis=-1)
    with np.errstate(invalid="ignore"):
        lo = np.where(ok[..., None], W, np.inf).min(axis=0)
        hi = np.where(ok[..., None], W, -np.inf).max(axis=0)
    return (lo < 0).all(axis=-1) & (hi > 0).all(axis=-1) & (ok.sum(axis=0) > D)


def slow_scores(ev: Evaluation | None) -> dict:
    """The metrics from a complete :class:`Evaluation` (wrenches and barriers at every
    pose): the straightforward path, kept as the fast path's cross-check (tests)."""
    if ev is None:
        return invalid_scores()
    grid = ev.field.grid
    mask = np.broadcast_to(grid.test[:, :, None], grid.shape)
    W = ev.W[:, mask]  # (C, P, D) over test poses
    caged = ev.caged[:, mask]
    feas = ev.field.feasible[mask]
    # the hull is only built where the cheap test cannot already say "radius 0"
    need_c = _origin_in_box(W, caged) & feas
    s = ev.sets
    per_pose = []
    for p in range(W.shape[1]):
        if not feas[p]:
            per_pose.append({"feasible": False, "cageable": False, "radius": 0.0, "radius_caged": 0.0})
            continue
        cg = bool(caged[:, p].any())
        r = explicit_minkowski_radius(s.left[s.off_left[p]:s.off_left[p + 1]],
                                      s.right[s.off_right[p]:s.off_right[p + 1]])
        per_pose.append({"feasible": True, "cageable": cg, "radius": r,
                         "radius_caged": ball_radius(W[caged[:, p], p]) if need_c[p] else 0.0})
    out = aggregate(per_pose)
    out["valid"] = True
    return out
