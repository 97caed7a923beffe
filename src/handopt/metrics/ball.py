"""Radius of the largest origin-centred ball inside the convex hull of a wrench set (§6)."""
from __future__ import annotations

import numpy as np

__all__ = ["ball_radius"]


def ball_radius(points: np.ndarray, rel_tol: float = 1e-7) -> float:
    """Ferrari–Canny radius r(W) of a point set.

    Parameters
    ----------
    points : (m, D) array
        Wrench points (N); rows with NaN are ignored.

    Returns
    -------
    float
        ``max(0, min over facets of the origin's distance to the facet plane)``; 0 when
        the set has fewer than D + 1 affinely independent points or the origin is not
        strictly inside the hull. Flatness and the radius are judged relative to the
        largest wrench component: below ``rel_tol`` of it they are numerical zero (the
        finite-difference wrenches themselves are only that precise).
    """
    W = np.asarray(points, dtype=float)
    if W.ndim != 2:
        raise ValueError("points must be (m, D)")
    W = W[~np.isnan(W).any(axis=1)]
    m, D = W.shape
    if m < D + 1:
        return 0.0
    # cheap rejection: the origin must be strictly inside the bounding box
    if (W.min(axis=0) >= 0).any() or (W.max(axis=0) <= 0).any():
        return 0.0
    W = np.unique(W, axis=0)
    if W.shape[0] < D + 1:
        return 0.0
    scale = float(np.abs(W).max())
    centred = W - W.mean(axis=0)
    sv = np.linalg.svd(centred, compute_uv=False)
    if sv[-1] <= rel_tol * max(scale, 1e-300) * np.sqrt(W.shape[0]):
        return 0.0
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(W)
    except QhullError:
        return 0.0
    dist = -hull.equations[:, -1]  # unit outward normals: n·x + b ≤ 0 inside
    r = float(dist.min())
    return r if r > rel_tol * scale else 0.0
