"""Contacts of discs with an object: one per local minimum of the boundary distance.

A fingertip disc of radius ρ centred at p overlaps the object wherever the boundary comes
within ρ of p. For a convex object the distance from p to the boundary has one local
minimum, the signed distance s(p), so one contact with overlap ρ − s(p) describes the
touch exactly. In a concave corner of a polygon a disc touches both walls: the distance
along the boundary has a local minimum on each wall. One contact at the nearer wall alone
makes the potential φ(ρ − min(d₁, d₂)) kinked along the corner's bisector, where a disc
pressed into the corner comes to rest, and no smooth solver settles there. Counting
every local minimum closer than ρ as a contact gives Σ φ(ρ − dᵢ), smooth wherever each
wall's foot point stays inside its edge.

For a simple polygon the local minima of the distance from an outside point p to the
boundary are the perpendicular feet on edges with p on their outer side, and the convex
vertices whose normal cone holds p; a reflex vertex never is one (the compiled search:
:mod:`handopt.families.fractal.kernels.contacts`). Where the exterior angle at a reflex
vertex is obtuse, a foot can leave its edge over the reflex end while closer than ρ;
there the contact stops, a jump in the potential. The built-in L and T shapes have
right-angled corners, where a foot can only reach the reflex end at zero distance from
the other wall.
"""
from __future__ import annotations

import numpy as np

from handopt.families.fractal.distance import identity_cache, object_sdf2
from handopt.families.fractal.kernels.contacts import contacts_kernel

__all__ = ["object_contacts", "concave_polygon"]


@identity_cache
def concave_polygon(shape) -> np.ndarray | None:
    """The vertices (V, 2), counter-clockwise, of ``shape`` when it is one polygon with a
    reflex vertex and nothing else; None otherwise (its contacts are those of the sdf)."""
    if not (hasattr(shape, "poly_offsets") and hasattr(shape, "circles")):
        return None
    for name in ("circles", "ellipses", "capsules"):
        a = getattr(shape, name, None)
        if a is not None and np.size(a):
            return None
    offs = getattr(shape, "poly_offsets")
    if offs is None or np.size(offs) != 2:
        return None
    V = np.asarray(shape.poly_vertices, dtype=np.float64).reshape(-1, 2)
    x, y = V[:, 0], V[:, 1]
    if np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y) < 0.0:
        V = V[::-1]
    e_in = V - np.roll(V, 1, axis=0)
    e_out = np.roll(V, -1, axis=0) - V
    turn = e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0]
    return np.array(V, order="C") if np.any(turn < 0.0) else None  # writable: see distance._prim


def object_contacts(shape, p, cutoff: float, *, hessian: bool = True):
    """Contacts of discs of radius ``cutoff`` centred at object-frame points ``p``.

    Parameters
    ----------
    p : (P, 2) points in the object frame, m.
    cutoff : float
        Disc radius ρ, m: local minima at distance ρ or more touch nothing.

    Returns
    -------
    tip : (m,) int64
        The point each contact belongs to, ascending; every point has at least one entry.
    s : (m,) distance to the contact's boundary point, m (signed: the sdf for a point
        inside the object, whose one entry is the sdf's).
    g : (m, 2) unit outward normal at the contact, the gradient of ``s`` in p.
    S : (m, 2, 2) Hessian of ``s`` in p, 1/m (None where :func:`object_sdf2` gives none).

    Unless ``shape`` is one polygon with a reflex vertex, there is one entry per point and
    it is exactly :func:`handopt.families.fractal.distance.object_sdf2`'s.
    """
    p = np.ascontiguousarray(np.asarray(p, dtype=np.float64).reshape(-1, 2))
    s, g, S = object_sdf2(shape, p, hessian=hessian)
    V = concave_polygon(shape)
    if V is None:
        return np.arange(p.shape[0], dtype=np.int64), s, g, S
    return contacts_kernel(V, p, float(cutoff), s, g, S)
