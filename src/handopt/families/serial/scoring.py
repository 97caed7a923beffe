"""Fast scoring of one (design, object): the six §6 metrics, exactly.

:func:`field_scores` returns what :func:`handopt.testing.slow_scores.slow_scores` returns
for ``evaluate._complete(...)`` (without ``valid``), but

- takes the fingers' wrench sets at the test poses only
  (``with_sets`` of :func:`handopt.families.serial.tables.iter_shared_hand_fields`);
- computes escape barriers with the flood of :mod:`handopt.families.serial.kernels.caging`
  (bit-identical to the union–find) and keeps only the caged flags at the test poses;
- computes each radius in numba: the Minkowski sum's by support queries
  (:mod:`handopt.families.serial.kernels.minkowski`), the caged pairs' by a certified hull
  radius (:mod:`handopt.families.serial.kernels.hull`). Where a threshold decision is too
  close to call for the rounding of either computation, or a certificate is not tight,
  that pose falls back to the explicit path (:func:`explicit_minkowski_radius`,
  :func:`ball_radius`): the decisions are always the reference's.
"""
from __future__ import annotations

import numpy as np

from handopt.families.serial.ball import ball_radius
from handopt.families.serial.kernels.hull import hull_work
from handopt.families.serial.kernels.scoring import REL_TOL, caged_at, pose_radius, score_sets
from handopt.families.serial.metrics import aggregate_arrays
from handopt.families.serial.minkowski import explicit_minkowski_radius
from handopt.families.serial.wrench_sets import PoseWrenches, pose_indices_of_tests

__all__ = ["field_scores", "cageable_scores", "pose_arrays", "radius_fast"]


def field_scores(E, feasible, grid, sets: PoseWrenches, eps_cage, caged=None) -> dict:
    """The six METRICS of one (design, object), equal to ``slow_scores(_complete(...))``.

    Parameters
    ----------
    E : (C, nx, ny, nt) float64
        Hand energies of the sampled commands (J), +inf at infeasible poses.
    feasible : (nx, ny, nt) bool
    grid : handopt.families.serial.grids.PoseGrid
    sets : PoseWrenches
        The fingers' wrench sets at the grid's test poses.
    eps_cage : float
        Caging threshold ε_cage (J).
    caged : (C, T) bool, optional
        The caged flags at the test poses, when already computed (by
        :func:`~handopt.families.serial.kernels.motion.caged_and_rest_states`).

    Returns
    -------
    dict
        :data:`handopt.families.serial.metrics.METRICS` → float (N for the radius metrics).
    """
    return aggregate_arrays(*pose_arrays(E, feasible, grid, sets, eps_cage, caged)[:4])


def cageable_scores(feasible_t: np.ndarray, sets: PoseWrenches, caged: np.ndarray) -> dict:
    """The METRICS from wrench sets known only at the cageable test poses (resolution
    ``wrench_sets: cageable``): all as :func:`field_scores` gives them but
    ``manipulability_free``, which needs the radius at every feasible pose: NaN.

    ``feasible_t`` (T,) bool the test poses' feasibility, ``caged`` (C, T) bool."""
    r, rc, cg, fe, _ = _score(feasible_t, sets, caged, False)
    out = aggregate_arrays(r, rc, cg, fe)
    out["manipulability_free"] = float("nan")
    return out


def _score(feas_t, sets: PoseWrenches, caged, free: bool):
    D = sets.left.shape[1]
    r, rc, cg, fe, fb = score_sets(np.ascontiguousarray(feas_t, dtype=np.bool_), sets.left, sets.off_left,
                                   sets.row_left, sets.right, sets.off_right, sets.row_right, caged, D, REL_TOL, free)
    for p in np.flatnonzero(fb):  # decisions too close to call: the explicit path decides
        if fb[p] & 1:
            r[p] = explicit_minkowski_radius(sets.left[sets.off_left[p]:sets.off_left[p + 1]],
                                             sets.right[sets.off_right[p]:sets.off_right[p + 1]])
        if fb[p] & 2:
            use = caged[:, p] & (sets.row_left[p] >= 0)
            rc[p] = ball_radius(sets.left[sets.row_left[p, use]] + sets.right[sets.row_right[p, use]])
    return r, rc, cg, fe, fb


def pose_arrays(E, feasible, grid, sets: PoseWrenches, eps_cage, caged=None):
    """Per test pose (C order over (x, y, θ), as ``E[:, mask]``), same arguments as
    :func:`field_scores`.

    Returns
    -------
    radius, radius_caged : (P,) float64 (N)
    cageable, feasible : (P,) bool
    fallback : (P,) int8, bit 0 / bit 1 set where radius / radius_caged came from the
        explicit path (a decision too close to call, or a failed self-check)
    """
    E = np.ascontiguousarray(E, dtype=np.float64)
    feas = np.ascontiguousarray(feasible, dtype=np.bool_)
    C, nx, ny, nt = E.shape
    tidx = pose_indices_of_tests(grid)
    if caged is None:
        caged = caged_at(E.reshape(C, -1), feas.ravel(), nx, ny, nt, tidx, float(eps_cage))
    return _score(feas.ravel()[tidx], sets, caged, True)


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
