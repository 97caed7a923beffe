"""Compiled contacts of discs with a concave polygon: one per local minimum of the distance.

For a simple polygon the local minima of the distance from an outside point p to the
boundary are the perpendicular feet on edges with p on their outer side, and the convex
vertices whose normal cone holds p; a reflex vertex never is one. :func:`_polygon_features`
lists those closer than a cutoff for one point; :func:`contacts_kernel` does so for every
point, keeping the sdf's contact where there is none. Why every local minimum is a
contact, and the public wrapper, are in :mod:`handopt.families.fractal.contacts`.
"""
from __future__ import annotations

import math

import numpy as np

from handopt.jit import kernel

__all__: list[str] = []  # kernels only: the public wrapper is handopt.families.fractal.contacts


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
def contacts_kernel(V, p, cutoff, s, g, S):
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
