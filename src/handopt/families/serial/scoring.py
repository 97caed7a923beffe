"""Fast scoring of one (design, object) energy field: the six §6 metrics, exactly.

:func:`field_scores` returns what :func:`handopt.testing.slow_scores.slow_scores` returns
for ``evaluate._complete(...)`` (without ``valid``), but

- computes wrenches only at the test poses (the finite-difference rule and arithmetic of
  :func:`handopt.families.serial.wrench.wrench_field`, so the same bits);
- computes escape barriers with the flood of :mod:`handopt.families.serial.kernels.caging` (bit-identical
  to the union–find) and keeps only the caged flags at the test poses;
- computes each ball radius in numba: the exact rejections of
  :func:`handopt.families.serial.ball.ball_radius` (too few points, origin not strictly inside
  the bounding box), then a certified hull radius (:mod:`handopt.families.serial.kernels.hull`, which
  also proves most sets non-flat), and ball_radius's flatness rule where it is not.
  Where a threshold decision (flatness, ``r > rel_tol·scale``) is too close to call for
  the rounding of either computation, or the certificate is not tight, or a hull
  self-check fails, that pose falls back to ``ball_radius`` itself: the decisions are
  always the reference's, and accepted radii agree with qhull's to ``ACCURACY``.
"""
from __future__ import annotations

import numpy as np

from handopt.families.serial.ball import ball_radius
from handopt.families.serial.kernels.hull import hull_work
from handopt.families.serial.kernels.scoring import REL_TOL, caged_at, pose_radius, pose_wrenches, score_poses
from handopt.families.serial.metrics import aggregate_arrays

__all__ = ["field_scores", "pose_arrays", "radius_fast"]


def _pose_rows(E, feas, i, j, t, hs, inv_L, D):
    """(C, D) wrench rows at one pose with NaN rows, exactly as wrench_field has them."""
    W = np.empty((E.shape[0], D))
    ok = np.empty(E.shape[0], np.bool_)
    pose_wrenches(E, feas, i, j, t, hs[0], hs[1], hs[2], inv_L, D, W, ok)
    W[~ok] = np.nan
    return W


def field_scores(E, feasible, test, steps, L, two_d, eps_cage) -> dict:
    """The six METRICS of one (design, object) field, equal to ``slow_scores(_complete(...))``.

    Parameters
    ----------
    E : (C, nx, ny, nt) float64
        Hand energies (J), +inf at infeasible poses.
    feasible : (nx, ny, nt) bool
    test : (nx, ny) bool
        Test poses (every orientation of a marked (x, y) is a test pose).
    steps : (hx, hy, hθ)
        Grid steps (m, m, rad).
    L : float
        Characteristic length (m); torques are divided by it.
    two_d : bool
        Drop the torque axis (continuous symmetry).
    eps_cage : float
        Caging threshold ε_cage (J).

    Returns
    -------
    dict
        :data:`handopt.families.serial.metrics.METRICS` → float (N for the radius metrics).
    """
    return aggregate_arrays(*pose_arrays(E, feasible, test, steps, L, two_d, eps_cage)[:4])


def pose_arrays(E, feasible, test, steps, L, two_d, eps_cage):
    """Per test pose (C order over (x, y, θ), as ``E[:, mask]``), same arguments as
    :func:`field_scores`.

    Returns
    -------
    radius, radius_caged : (P,) float64 (N)
    cageable, feasible : (P,) bool
    fallback : (P,) int8, bit 0 / bit 1 set where radius / radius_caged came from
        ``ball_radius`` (a decision too close to call, or a failed hull self-check)
    """
    E = np.ascontiguousarray(E, dtype=np.float64)
    feas = np.ascontiguousarray(feasible, dtype=np.bool_)
    C, nx, ny, nt = E.shape
    D = 2 if two_d else 3
    hs = tuple(float(s) for s in steps)
    inv_L = 1.0 / float(L)  # as wrench_field computes it
    mask = np.broadcast_to(np.asarray(test, bool)[:, :, None], (nx, ny, nt))
    ti, tj, tt = (a.astype(np.int64) for a in np.nonzero(mask))  # C order: the means sum alike
    tidx = (ti * ny + tj) * nt + tt
    caged = caged_at(E.reshape(C, -1), feas.ravel(), nx, ny, nt, tidx, float(eps_cage))
    r, rc, cg, fe, fb = score_poses(E, feas, ti, tj, tt, hs[0], hs[1], hs[2], inv_L, D, caged, REL_TOL)
    for p in np.flatnonzero(fb):  # decisions too close to call: the reference decides
        W = _pose_rows(E, feas, ti[p], tj[p], tt[p], hs, inv_L, D)
        if fb[p] & 1:
            r[p] = ball_radius(W)
        if fb[p] & 2:
            rc[p] = ball_radius(W[caged[:, p]])
    return r, rc, cg, fe, fb


def radius_fast(points: np.ndarray) -> float:
    """:func:`ball_radius` (default rel_tol) through the fast path, for tests and tools.

    Parameters
    ----------
    points : (m, D) array, D = 2 or 3 (N); rows with NaN are ignored.
    """
    W = np.asarray(points, dtype=np.float64)
    X = np.ascontiguousarray(W[~np.isnan(W).any(axis=1)])
    back, r = pose_radius(X, X.shape[0], X.shape[1], REL_TOL, np.empty_like(X), hull_work(max(X.shape[0], 1)))
    return ball_radius(W) if back else r
