"""The object's signed distance, its gradient and its Hessian at many points.

The fractal hands' compliant contact model (:mod:`handopt.families.fractal.grasp`) needs the
object's sdf, its gradient and its Hessian at every touching fingertip many times per
solve. :func:`object_sdf2` gives all three from one compiled pass over the shape's
primitive arrays (:mod:`handopt.families.fractal.kernels.distance`), packed once per shape
(:func:`identity_cache`); a shape known only by its ``sdf`` falls back to a finite
difference of its gradient.
"""
from __future__ import annotations

import functools

import numpy as np

from handopt.families.fractal.kernels.distance import sdf2_kernel

__all__ = ["object_sdf2", "identity_cache"]


def identity_cache(fn):
    """Memoise ``fn(obj)`` on the identity of an immutable ``obj`` (a frozen Shape or spec).

    A grasp solve asks for the same shape's packed arrays thousands of times; packing costs
    more than the compiled evaluation it feeds. The object itself is kept with its value,
    so a recycled ``id`` never returns another object's value.
    """
    seen: dict = {}

    @functools.wraps(fn)
    def cached(obj):
        hit = seen.get(id(obj))
        if hit is not None and hit[0] is obj:
            return hit[1]
        if len(seen) >= 64:
            seen.clear()
        val = fn(obj)
        seen[id(obj)] = (obj, val)
        return val

    return cached


def _prim(shape, name, ncol):
    a = getattr(shape, name, None)
    if a is None or np.size(a) == 0:
        return np.zeros((0, ncol))
    # a writable copy: numba types a read-only array apart, and compiles every kernel
    # again (some 20 s) for each mix of read-only and writable arguments it meets
    return np.array(a, dtype=np.float64, order="C").reshape(-1, ncol)


@identity_cache
def _packed(shape):
    """The kernel's primitive arrays of ``shape`` (C-contiguous, writable copies), or None
    when it has none."""
    if not (hasattr(shape, "poly_offsets") and hasattr(shape, "circles")):
        return None
    offs = getattr(shape, "poly_offsets")
    offs = np.zeros(1, np.int64) if offs is None or np.size(offs) == 0 else \
        np.array(offs, dtype=np.int64, order="C").ravel()
    return (_prim(shape, "circles", 3), _prim(shape, "ellipses", 5), _prim(shape, "capsules", 5),
            _prim(shape, "poly_vertices", 2), offs)


def object_sdf2(shape, p, *, hessian: bool = True, fd_step: float = 1e-6):
    """Signed distance, unit outward gradient and Hessian of ``shape`` at object-frame points.

    Uses the shape's primitive arrays (``circles``, ``ellipses``, ``capsules``,
    ``poly_vertices``, ``poly_offsets``; handopt.objects conventions) in closed form.  A
    shape without them falls back to ``shape.sdf``/``shape.sdf_grad`` and a central
    difference (step ``fd_step``, m) of the gradient for the Hessian.

    Parameters
    ----------
    p : (m, 2) points in the object frame, m.

    Returns
    -------
    s (m,) m; g (m, 2) unit; S (m, 2, 2) 1/m (None when ``hessian`` is False on the
    fallback path).
    """
    p = np.ascontiguousarray(np.asarray(p, dtype=np.float64).reshape(-1, 2))
    packed = _packed(shape)
    if packed is not None:
        m = p.shape[0]
        s, g, S = np.empty(m), np.empty((m, 2)), np.empty((m, 2, 2))
        sdf2_kernel(p, *packed, s, g, S)
        return s, g, S
    s = np.asarray(shape.sdf(p), dtype=float)
    g = np.asarray(shape.sdf_grad(p), dtype=float)
    g = g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-300)
    if not hessian:
        return s, g, None
    m, h = p.shape[0], fd_step
    ex, ey = np.array([h, 0.0]), np.array([0.0, h])
    gg = np.asarray(shape.sdf_grad(np.concatenate([p + ex, p - ex, p + ey, p - ey])), dtype=float)
    S = np.empty((m, 2, 2))
    S[:, :, 0] = (gg[:m] - gg[m:2 * m]) / (2 * h)
    S[:, :, 1] = (gg[2 * m:3 * m] - gg[3 * m:]) / (2 * h)
    return s, g, 0.5 * (S + S.transpose(0, 2, 1))
