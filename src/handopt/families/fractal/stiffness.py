"""Object stiffness of a compliant grasp: Schur complement, eq. 17–18 parts, λ_min.

Conventions
-----------
Hessians are over u = (q, Θ) = (x, y, θ_o, joints…, a) in SI units.  The 3×3 results are
returned with the object-rotation row and column scaled by 1/L (L the object's
characteristic length), so every entry is in N/m and eigenvalues compare translations
with rotations of the boundary (a rotation δθ moves boundary points by up to L·δθ).

Stability: ``stable ⇔ λ_min > STABLE_REL_TOL · max|λ|`` of the (scaled) K_q — a relative
tolerance, so that a stiffness that is zero in exact arithmetic (a rank-deficient K¹, the
Schur complement of a joint with no stiffness) but comes out at rounding level counts as
zero.  For an object with continuous symmetry (a circle) rotation about the centroid is
a symmetry, not a motion, so λ_min is taken over the translational 2×2 block (as the
circle's wrench space is 2-D, docs/model.md §3).
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as _sl

from handopt.families.fractal.kernels.grasp import STABLE_REL_TOL

__all__ = ["STABLE_REL_TOL", "schur_stiffness", "scale_torque", "min_eigenvalue", "object_stiffness"]


def schur_stiffness(H, keep, free) -> np.ndarray:
    """Stiffness seen on coordinates ``keep`` when ``free`` coordinates re-equilibrate.

    K = H_kk − H_kf H_ff⁺ H_fk (pseudo-inverse, so modes with no stiffness and no coupling,
    e.g. the joints of a non-touching subtree when k_s = 0, drop out).  Coordinates in
    neither list are locked.

    Parameters
    ----------
    H : (m, m) Hessian.  keep, free : index arrays.

    Returns
    -------
    (len(keep), len(keep)) symmetric ndarray.
    """
    H = 0.5 * (np.asarray(H, dtype=float) + np.asarray(H, dtype=float).T)
    keep, free = np.asarray(keep, dtype=int), np.asarray(free, dtype=int)
    Hkk = H[np.ix_(keep, keep)]
    if free.size == 0:
        return Hkk
    Hff = H[np.ix_(free, free)]
    Hkf = H[np.ix_(keep, free)]
    w, V = _sl.eigh(Hff, check_finite=False, driver="evd")
    tol = 1e-12 * max(np.max(np.abs(w)), 1e-300)
    inv = np.where(np.abs(w) > tol, 1.0 / np.where(np.abs(w) > tol, w, 1.0), 0.0)
    X = Hkf @ V
    K = Hkk - (X * inv) @ X.T
    return 0.5 * (K + K.T)


def scale_torque(K, L: float) -> np.ndarray:
    """Scale the rotation row and column (index 2) of a 3×3 stiffness by 1/L, m."""
    D = np.array([1.0, 1.0, 1.0 / L])
    return np.asarray(K, dtype=float) * np.outer(D, D)


def min_eigenvalue(K, rotation_is_symmetry: bool = False) -> float:
    """λ_min of a scaled 3×3 stiffness (of its translational block for circles), N/m."""
    K = np.asarray(K, dtype=float)
    sub = K[:2, :2] if rotation_is_symmetry else K
    return float(np.linalg.eigvalsh(sub)[0])


def object_stiffness(H, K1, K2, *, locked, L: float, rotation_is_symmetry: bool = False) -> dict:
    """K_q, K¹, K² on the object pose and the stability verdict.

    Parameters
    ----------
    H, K1, K2 : (3 + nΘ, 3 + nΘ)
        Potential Hessian over (q, Θ) and its first/second-order parts (eq. 17).
    locked : (nΘ,) bool
        Hand coordinates that do not re-equilibrate (the actuator, joints on a limit).
    L : float
        Object characteristic length, m.
    rotation_is_symmetry : bool
        True for circles (see module docstring).

    Returns
    -------
    dict with ``K_q``, ``K1``, ``K2`` (3×3 scaled, N/m; K1, K2 are the q-blocks of eq. 18 —
    by Prop. 4 the joints are instantaneously still, so these are the paper's quadratic
    forms), ``eigenvalues`` (3,) of K_q ascending, ``lambda_min`` and ``stable``.
    """
    locked = np.asarray(locked, dtype=bool)
    free = 3 + np.flatnonzero(~locked)
    Kq = scale_torque(schur_stiffness(H, [0, 1, 2], free), L)
    K1q = scale_torque(np.asarray(K1)[:3, :3], L)
    K2q = scale_torque(np.asarray(K2)[:3, :3], L)
    eig = np.linalg.eigvalsh(Kq)
    lam = min_eigenvalue(Kq, rotation_is_symmetry)
    scale = float(np.max(np.abs(eig))) if eig.size else 0.0
    stable = bool(np.all(np.isfinite(Kq)) and scale > 0 and lam > STABLE_REL_TOL * scale)
    return {"K_q": Kq, "K1": K1q, "K2": K2q, "eigenvalues": eig, "lambda_min": lam, "stable": stable}
