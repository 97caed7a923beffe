"""The hand and shape arguments of the compiled Fractal Hand potential.

:func:`handopt.families.fractal.kernels.potential.potential_u` (and the grasp objective
the compiled solver calls) takes the hand and the object as tuples of arrays: numba
cannot take a dataclass or a Shape. :func:`hand_arrays` and :func:`shape_arrays` build
them, once per spec and once per shape (:func:`handopt.families.fractal.distance.identity_cache`).
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from handopt.families.fractal.contacts import concave_polygon
from handopt.families.fractal.design import FractalSpec, n_finger_joints, n_tips, tree
from handopt.families.fractal.distance import _packed, identity_cache

__all__ = ["hand_arrays", "shape_arrays"]


@lru_cache(maxsize=None)
def _tables(n):
    t = tree(n)
    nt = 2 ** (n - 1)
    chain = np.array([np.flatnonzero(t.anc[k]) for k in range(nt)], dtype=np.int64).reshape(nt, n)
    return np.ascontiguousarray(t.parent.astype(np.int64)), np.ascontiguousarray(t.side.astype(np.float64)), chain


@identity_cache
def hand_arrays(spec: FractalSpec) -> tuple:
    """The hand argument of :func:`~handopt.families.fractal.kernels.potential.potential_u`:
    (nj, nt, n, d_w, d_p, r, ρ, parent, side, chain, k_c, hertz, k_s, F_a), with the
    tree's tables and the level geometry as arrays."""
    parent, side, chain = _tables(spec.n)
    return (n_finger_joints(spec), n_tips(spec), spec.n, np.asarray(spec.d_w + (0.0,), dtype=float),
            np.asarray(spec.d_p + (0.0,), dtype=float), float(spec.r), float(spec.rho), parent, side, chain,
            float(spec.k_c), spec.contact == "hertz", float(spec.k_s), float(spec.F_a))


@identity_cache
def shape_arrays(shape) -> tuple | None:
    """The shape argument of :func:`~handopt.families.fractal.kernels.potential.potential_u`:
    the sdf kernel's primitive arrays, the vertices of a concave polygon ((0, 2) when there
    is none) and whether it is one; None for a shape without primitive arrays (its
    potential is composed in Python)."""
    packed = _packed(shape)
    if packed is None:
        return None
    V = concave_polygon(shape)
    return packed + ((np.zeros((0, 2)), False) if V is None else (V, True))
