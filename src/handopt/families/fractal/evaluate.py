"""Per-(design, object) evaluation of a Fractal Hand and single-pose inspection.

Test poses (docs/model.md §7): the closing axis is the world x-axis (the line through both
finger bases, y = 0), and the hand closes along it from both sides, so the object's
centroid is placed at x = 0 (mid-way between the bases) and at y ∈ ``offsets`` (default
−10, 0, +10 mm, i.e. on the axis and 10 mm across it either way), at every orientation of
one symmetry period in ``angle_step`` steps (2π/k for k-fold symmetry, 2π without
symmetry, a single orientation for a circle).
"""
from __future__ import annotations

import math
import time

import numpy as np

from handopt.families.fractal.design import FractalSpec, n_finger_joints
from handopt.families.fractal.grasp import PRELOAD_SHARE, SETTLE_BOUND, GraspResult, solve_grasp

__all__ = ["DEFAULT_OFFSETS", "grasp_test_poses", "evaluate_fractal", "inspect_fractal", "METRIC_KEYS",
           "SETTLE_RULE"]

DEFAULT_OFFSETS = (-0.01, 0.0, 0.01)
METRIC_KEYS = ("stable_fraction", "mean_min_stiffness", "mean_contacts", "mean_displacement",
               "settled_fraction", "mean_preload", "n_poses", "eval_seconds")
#: The settled rule as ``inspect`` states it.
SETTLE_RULE = (f"settled: both stages converged, the object stayed within {SETTLE_BOUND:g} L of its test pose "
               f"and the total normal contact force (preload) is at least {PRELOAD_SHARE:.0%} of F_a")


def grasp_test_poses(shape, offsets=DEFAULT_OFFSETS, angle_step: float = math.radians(15.0)) -> np.ndarray:
    """Test poses (x, y, θ) for ``shape``, shape (len(offsets)·n_angles, 3), m and rad.

    Orientations are k·angle_step for k = 0 … ⌈period/angle_step⌉ − 1 with period
    2π/symmetry_order (2π when the order is 1); one orientation (0) for a circle (order 0).
    """
    order = int(shape.symmetry_order)
    if order == 0:
        angles = np.zeros(1)
    else:
        period = 2.0 * math.pi / max(order, 1)
        angles = np.arange(int(math.ceil(period / angle_step - 1e-9))) * angle_step
    offs = np.asarray(offsets, dtype=float).ravel()
    return np.array([(0.0, y, t) for y in offs for t in angles], dtype=float).reshape(-1, 3)


def _safe_solve(spec, shape, pose):
    try:
        r = solve_grasp(spec, shape, pose)
    except (ArithmeticError, ValueError, np.linalg.LinAlgError, FloatingPointError):
        return None  # a numerically failed solve counts as not stable (docs/model.md §7 metrics)
    return r


def evaluate_fractal(spec: FractalSpec, shape, *, offsets=DEFAULT_OFFSETS,
                     angle_step: float = math.radians(15.0)) -> dict:
    """Grasp ``shape`` at every test pose and aggregate the metrics.

    Returns
    -------
    dict
        ``stable_fraction`` (share of poses with a settled grasp and λ_min(K_q) > 0),
        ``mean_min_stiffness`` (mean λ_min over poses, 0 for unstable ones; N/m with the
        torque rows scaled by 1/L), ``mean_contacts`` (contacts after settling; a tip in a
        concave corner makes one per wall), ``mean_displacement`` (m, object travel from
        the test pose), ``settled_fraction``, ``mean_preload`` (N: the total normal contact
        force after release, mean over poses, 0 where the grasp did not settle),
        ``n_poses`` and ``eval_seconds`` (wall time). A failed solve counts as unstable,
        0 contacts and displacement L.
    """
    t0 = time.perf_counter()
    poses = grasp_test_poses(shape, offsets, angle_step)
    stable = np.zeros(len(poses), dtype=bool)
    settled = np.zeros(len(poses), dtype=bool)
    lam = np.zeros(len(poses))
    contacts = np.zeros(len(poses))
    preload = np.zeros(len(poses))
    disp = np.full(len(poses), float(shape.L))
    for i, pose in enumerate(poses):
        r = _safe_solve(spec, shape, pose)
        if r is None:
            continue
        ok = bool(r.stable and np.isfinite(r.lambda_min))
        stable[i], settled[i] = ok, r.settled
        lam[i] = r.lambda_min if ok else 0.0
        contacts[i] = r.n_contacts
        preload[i] = r.preload if r.settled else 0.0
        disp[i] = r.displacement if np.isfinite(r.displacement) else float(shape.L)
    n = max(len(poses), 1)
    return {
        "stable_fraction": float(stable.sum() / n),
        "mean_min_stiffness": float(lam.mean()) if len(poses) else 0.0,
        "mean_contacts": float(contacts.mean()) if len(poses) else 0.0,
        "mean_displacement": float(disp.mean()) if len(poses) else 0.0,
        "settled_fraction": float(settled.sum() / n),
        "mean_preload": float(preload.mean()) if len(poses) else 0.0,
        "n_poses": int(len(poses)),
        "eval_seconds": float(time.perf_counter() - t0),
    }


def _lst(a):
    return np.asarray(a, dtype=float).tolist()


def grasp_report(spec: FractalSpec, r: GraspResult) -> dict:
    """JSON-able dictionary of one grasp result (SI units, lists for arrays)."""
    nj = n_finger_joints(spec)
    act = r.delta > 0
    return {
        "pose": _lst(r.q0),
        "settled_pose": _lst(r.q),
        "theta_finger1": _lst(r.Theta[:nj]),
        "theta_finger2": _lst(r.Theta[nj:2 * nj]),
        "opening": float(r.Theta[-1]),
        "converged": bool(r.converged),
        "settled": bool(r.settled),
        "status": r.status,
        "preload": float(r.preload),
        "preload_bound": float(PRELOAD_SHARE * spec.F_a),
        "settle_rule": SETTLE_RULE,
        "displacement": float(r.displacement),
        "rotation": float(r.rotation),
        "n_contacts": int(r.n_contacts),
        "contacts": {
            "tip": r.tips[act].tolist(),
            "points": _lst(r.points[act]),
            "normals": _lst(r.normals[act]),
            "overlaps": _lst(r.delta[act]),
            "forces": _lst(r.force[act]),
        },
        "K_q": _lst(r.K_q),
        "K1": _lst(r.K1),
        "K2": _lst(r.K2),
        "eigenvalues": _lst(r.eigenvalues),
        "lambda_min": float(r.lambda_min),
        "stable": bool(r.stable),
        "units": {"lengths": "m", "angles": "rad", "forces": "N",
                  "stiffness": "N/m (rotation row/column scaled by 1/L)"},
    }


def inspect_fractal(spec: FractalSpec, shape, pose=(0.0, 0.0, 0.0)) -> dict:
    """Solve one grasp at ``pose`` (x, y, θ; m, rad) and report it (JSON-able dict).

    Keys: ``pose``, ``settled_pose``, ``theta_finger1``, ``theta_finger2`` (rad),
    ``opening`` (a, m), ``converged``, ``settled``, ``status`` (one word: settled,
    drained, ejected, missed, max_iter, stalled), ``preload`` (total normal contact force,
    N), ``preload_bound`` (N, the least preload of a settled grasp), ``settle_rule`` (the
    rule in words), ``displacement`` (m), ``rotation``
    (rad), ``n_contacts``, ``contacts`` (tip indices, points, normals, overlaps m, forces
    N), ``K_q``, ``K1``, ``K2`` (3×3 lists, N/m), ``eigenvalues``, ``lambda_min``,
    ``stable``.
    """
    return grasp_report(spec, solve_grasp(spec, shape, pose))
