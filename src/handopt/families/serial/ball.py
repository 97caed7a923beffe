"""Radius of the largest origin-centred ball inside the convex hull of a wrench set (§6)."""
from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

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
    scale = float(np.abs(W).max())
    centred = W - W.mean(axis=0)
    # smallest singular value of the centred set, from its D×D scatter matrix
    smin = float(np.sqrt(max(np.linalg.eigvalsh(centred.T @ centred)[0], 0.0)))
    if smin <= rel_tol * scale * np.sqrt(m):
        return 0.0
    try:
        hull = ConvexHull(W)  # duplicates and interior points are qhull's to drop
    except QhullError:
        return 0.0
    dist = -hull.equations[:, -1]  # unit outward normals: n·x + b ≤ 0 inside
    r = float(dist.min())
    return r if r > rel_tol * scale else 0.0
