"""Pose bookkeeping shared by the energy tables and the wrench sets: which grid angle turns
the object into its mirror image, and the merging of finger-frame poses that palms share
(docs/model.md §10)."""
from __future__ import annotations

import math

import numpy as np

from handopt.objects.primitives import FIELDS

__all__ = ["mirror_angle"]


def mirror_angle(shape, thetas: np.ndarray, period: float) -> float | None:
    """β on the θ grid with mirror(shape) = R(β)·shape, or None.

    Checked on boundary samples: every mirrored point turned by −β must lie on the
    boundary of the shape (|sdf| < 1e-9 m).
    """
    pts = np.concatenate(shape.boundary())
    mirrored = pts * [-1.0, 1.0]
    cands = [0.0] if period == 0.0 else list(thetas - thetas[0])
    for beta in cands:
        c, s = math.cos(-beta), math.sin(-beta)
        rot = mirrored @ np.array([[c, s], [-s, c]])
        if np.abs(shape.sdf(rot)).max() < 1e-9:
            return float(beta)
    return None


_MIRROR_CACHE: dict = {}


def _mirror_angle_cached(shape, thetas: np.ndarray, period: float) -> float | None:
    """:func:`mirror_angle`, remembered per shape and θ grid: a sweep worker meets the
    same few objects in every task, and the test costs a few hundred distance samples."""
    prims = tuple((f, None if getattr(shape, f) is None else (getattr(shape, f).shape, getattr(shape, f).tobytes()))
                  for f in FIELDS)
    key = (prims, np.asarray(thetas, float).tobytes(), float(period))
    if key not in _MIRROR_CACHE:
        if len(_MIRROR_CACHE) >= 256:
            _MIRROR_CACHE.clear()
        _MIRROR_CACHE[key] = mirror_angle(shape, thetas, period)
    return _MIRROR_CACHE[key]


def _key(poses: np.ndarray) -> np.ndarray:
    # merge poses that differ only by the rounding of x + p/2 and friends
    return np.round(poses / 1e-9).astype(np.int64)


def _unique_rows(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first, inverse) of the distinct rows of ``keys`` (m, 3) int64, in lexicographic
    order, as ``np.unique(keys, axis=0, return_index=True, return_inverse=True)`` gives
    them; by a stable lexsort, several times faster than its sort of row records."""
    order = np.lexsort(keys.T[::-1])
    ks = keys[order]
    new = np.empty(len(keys), dtype=bool)
    new[:1] = True
    new[1:] = np.any(ks[1:] != ks[:-1], axis=1)
    inv = np.empty(len(keys), dtype=np.int64)
    inv[order] = np.cumsum(new) - 1
    return order[new], inv
