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
vertices whose normal cone holds p; a reflex vertex never is one. Where the exterior
angle at a reflex vertex is obtuse, a foot can leave its edge over the reflex end while
closer than ρ; there the contact stops, a jump in the potential. The built-in L and T
shapes have right-angled corners, where a foot can only reach the reflex end at zero
distance from the other wall.
"""
from __future__ import annotations

import math

import numpy as np

from handopt.families.fractal.kernels.distance import identity_cache, object_sdf2
from handopt.jit import kernel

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
    return np.ascontiguousarray(V) if np.any(turn < 0.0) else None


@kernel
def _polygon_features(V, px, py, cutoff, out_d, out_g, out_S):
    """Local minima of the distance from (px, py), outside the CCW polygon V, to its
    boundary that are closer than ``cutoff``; written to the outputs, count returned."""
    nv = V.shape[0]
    m = 0
    for j in range(nv):
        jp = j - 1 if j > 0 else nv - 1
        jn = j + 1 if j + 1 < nv else 0
        ax, ay = V[j, 0], V[j, 1]
        bx, by = V[jn, 0], V[jn, 1]
        ex, ey = bx - ax, by - ay
        le = math.hypot(ex, ey)
        if le == 0.0:
            continue
        t = ((px - ax) * ex + (py - ay) * ey) / (le * le)
        nx, ny = ey / le, -ex / le  # outward for a counter-clockwise polygon
        s = (px - ax) * nx + (py - ay) * ny
        if 0.0 < t < 1.0 and 0.0 < s < cutoff:
            out_d[m] = s
            out_g[m, 0], out_g[m, 1] = nx, ny
            out_S[m, 0, 0] = out_S[m, 0, 1] = out_S[m, 1, 0] = out_S[m, 1, 1] = 0.0
            m += 1
        # vertex j: a local minimum when convex and p lies in its normal cone
        ix, iy = ax - V[jp, 0], ay - V[jp, 1]
        if ix * ey - iy * ex <= 0.0:
            continue
        dx, dy = px - ax, py - ay
        if dx * ix + dy * iy < 0.0 or dx * ex + dy * ey > 0.0:
            continue
        d = math.hypot(dx, dy)
        if 0.0 < d < cutoff:
            gx, gy = dx / d, dy / d
            out_d[m] = d
            out_g[m, 0], out_g[m, 1] = gx, gy
            out_S[m, 0, 0] = gy * gy / d
            out_S[m, 0, 1] = out_S[m, 1, 0] = -gx * gy / d
            out_S[m, 1, 1] = gx * gx / d
            m += 1
    return m


@kernel
def _contacts_kernel(V, p, cutoff, s, g, S):
    P = p.shape[0]
    cap = P + 2 * P * V.shape[0]
    tip = np.empty(cap, dtype=np.int64)
    d = np.empty(cap)
    gg = np.empty((cap, 2))
    SS = np.empty((cap, 2, 2))
    m = 0
    for i in range(P):
        k = 0
        if 0.0 < s[i] < cutoff:
            k = _polygon_features(V, p[i, 0], p[i, 1], cutoff, d[m:], gg[m:], SS[m:])
        if k == 0:  # inside, out of reach, or a rounding tie at the cutoff: the sdf's contact
            d[m] = s[i]
            gg[m] = g[i]
            SS[m] = S[i]
            k = 1
        for j in range(k):
            tip[m + j] = i
        m += k
    return tip[:m], d[:m], gg[:m], SS[:m]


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
    it is exactly :func:`handopt.families.fractal.kernels.distance.object_sdf2`'s.
    """
    p = np.ascontiguousarray(np.asarray(p, dtype=np.float64).reshape(-1, 2))
    s, g, S = object_sdf2(shape, p, hessian=hessian)
    V = concave_polygon(shape)
    if V is None:
        return np.arange(p.shape[0], dtype=np.int64), s, g, S
    return _contacts_kernel(V, p, float(cutoff), s, g, S)
