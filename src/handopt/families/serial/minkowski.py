"""Ferrari–Canny radius of a two-finger wrench set W = W_L ⊕ W_R (a Minkowski sum, §6).

A hand's wrench set at a pose is every sum a + b of a left-finger wrench a ∈ W_L and a
right-finger wrench b ∈ W_R. :func:`minkowski_radius` is
:func:`handopt.families.serial.ball.ball_radius` of the enumerated sums, computed from the
fingers' sets by support queries (:mod:`handopt.families.serial.kernels.minkowski`,
O(|W_L| + |W_R|) per query) and certified; where the certificate or a threshold decision
is too close to call it falls back to :func:`explicit_minkowski_radius`, the enumeration.

Example: a cube of half-width 1 ⊕ an octahedron of radius 0.1 is a box with bevelled
edges and corners, whose facets nearest the origin are the cube's faces moved out by 0.1:

>>> import numpy as np
>>> cube = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
>>> octahedron = 0.1 * np.vstack([np.eye(3), -np.eye(3)])
>>> round(minkowski_radius(cube, octahedron), 12)
1.1
"""
from __future__ import annotations

import threading

import numpy as np

from handopt.families.serial.ball import ball_radius
from handopt.families.serial.kernels.minkowski import minkowski_work, pose_minkowski_radius

__all__ = ["explicit_minkowski_radius", "minkowski_radius", "minkowski_vertices"]

_local = threading.local()  # .work, .cap: this thread's minkowski_work arrays and their capacity


def _finger_set(W, name: str) -> np.ndarray:
    X = np.asarray(W, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] not in (2, 3):
        raise ValueError(f"{name} must be (m, 2) or (m, 3)")
    return np.ascontiguousarray(X[~np.isnan(X).any(axis=1)])


def _sets(WL, WR) -> tuple[np.ndarray, np.ndarray]:
    XL, XR = _finger_set(WL, "WL"), _finger_set(WR, "WR")
    if XL.shape[1] != XR.shape[1]:
        raise ValueError("WL and WR must have the same number of columns")
    return XL, XR


def explicit_minkowski_radius(WL, WR, rel_tol: float = 1e-7) -> float:
    """ball_radius of the enumerated Minkowski sum (the reference of :func:`minkowski_radius`).

    Parameters
    ----------
    WL, WR : (mL, D), (mR, D) array, D = 2 or 3
        The fingers' wrench sets (N); rows with NaN are ignored.
    rel_tol : float
        ball_radius's relative threshold.

    Returns
    -------
    float
        ``ball_radius`` (N) of the mL·mR sums a + b without duplicates; 0 if either set is
        empty. Costs O(mL·mR) memory and a qhull of up to mL·mR points.
    """
    XL, XR = _sets(WL, WR)
    if len(XL) == 0 or len(XR) == 0:
        return 0.0
    S = (XL[:, None, :] + XR[None, :, :]).reshape(-1, XL.shape[1])
    return ball_radius(np.unique(S, axis=0), rel_tol)


def minkowski_radius(WL, WR, rel_tol: float = 1e-7) -> float:
    """Ferrari–Canny radius of WL ⊕ WR, equal to :func:`explicit_minkowski_radius`.

    Parameters
    ----------
    WL, WR : (mL, D), (mR, D) array, D = 2 (fx, fy) or 3 (fx, fy, τ/L)
        The fingers' wrench sets (N); rows with NaN are ignored. Both usually contain the
        zero wrench (a finger that does not push).
    rel_tol : float
        ball_radius's relative threshold: flatness and radii below ``rel_tol`` × the sum's
        largest coordinate are zero.

    Returns
    -------
    float
        The radius (N) of the largest origin-centred ball inside conv(WL ⊕ WR); 0 when
        the sum is flat or the origin is not strictly inside. Certified to 5e-13 N of the
        enumeration's (qhull) value when the fast kernel decides, else the enumeration's.
    """
    XL, XR = _sets(WL, WR)
    mL, mR, D = len(XL), len(XR), XL.shape[1]
    if mL == 0 or mR == 0:
        return 0.0
    cap = getattr(_local, "cap", (0, 0))
    if mL > cap[0] or mR > cap[1]:  # grow (to powers of two), never shrink: one buffer per thread
        _local.cap = cap = (max(cap[0], 1 << (mL - 1).bit_length()), max(cap[1], 1 << (mR - 1).bit_length()))
        _local.work = minkowski_work(*cap)
    back, r = pose_minkowski_radius(XL, mL, XR, mR, D, float(rel_tol), _local.work)
    return explicit_minkowski_radius(XL, XR, rel_tol) if back else float(r)


def _extreme(X: np.ndarray) -> np.ndarray:
    """The vertices of conv X, or X itself when it has no full-dimensional hull."""
    from scipy.spatial import ConvexHull, QhullError

    if len(X) <= X.shape[1]:
        return X
    try:
        return X[ConvexHull(X).vertices]
    except QhullError:
        return X


def minkowski_vertices(WL, WR) -> np.ndarray:
    """The vertices (m, D) of conv(WL ⊕ WR) (N), for figures: the sums of the fingers' hull
    vertices, reduced to their own hull's (all of them for a flat set, which has no hull)."""
    XL, XR = _sets(WL, WR)
    if len(XL) == 0 or len(XR) == 0:
        return np.zeros((0, XL.shape[1]))
    A, B = _extreme(np.unique(XL, axis=0)), _extreme(np.unique(XR, axis=0))
    return _extreme(np.unique((A[:, None, :] + B[None, :, :]).reshape(-1, XL.shape[1]), axis=0))
