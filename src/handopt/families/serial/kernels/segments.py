"""Numba kernels for distances between points and segments in the plane.

Minima are taken on squared distances with one square root last; these kernels are the
building blocks of :mod:`handopt.families.serial.kernels.ellipses` and
:mod:`handopt.families.serial.kernels.geometry`.
"""
from __future__ import annotations

import math

from handopt.jit import kernel, nrt_free

__all__ = ["pt_seg_dist", "seg_seg_dist"]


@kernel(inline="always")
def _pt_seg_proj(px, py, ax, ay, bx, by):
    """(t, squared distance) of P's nearest point A + t(B − A) on segment AB."""
    dx = bx - ax
    dy = by - ay
    dd = dx * dx + dy * dy
    t = 0.0
    if dd > 0.0:
        t = ((px - ax) * dx + (py - ay) * dy) / dd
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
    ex = ax + t * dx - px
    ey = ay + t * dy - py
    return t, ex * ex + ey * ey


@kernel(inline="always")
def _pt_seg_dist2(px, py, ax, ay, bx, by):
    """Squared distance from P to segment AB (minima are taken on squares, one sqrt last)."""
    return _pt_seg_proj(px, py, ax, ay, bx, by)[1]


@kernel(inline="always")
def pt_seg_dist(px, py, ax, ay, bx, by):
    return math.sqrt(_pt_seg_dist2(px, py, ax, ay, bx, by))


@kernel(inline="always")
def _cross(ox, oy, ax, ay, bx, by):
    return (ax - ox) * (by - oy) - (ay - oy) * (bx - ox)


@kernel(inline="always")
def _seg_seg_dist2(ax, ay, bx, by, cx, cy, dx, dy):
    d1 = _cross(cx, cy, dx, dy, ax, ay)
    d2 = _cross(cx, cy, dx, dy, bx, by)
    d3 = _cross(ax, ay, bx, by, cx, cy)
    d4 = _cross(ax, ay, bx, by, dx, dy)
    if d1 * d2 < 0.0 and d3 * d4 < 0.0:
        return 0.0
    m = _pt_seg_dist2(ax, ay, cx, cy, dx, dy)
    v = _pt_seg_dist2(bx, by, cx, cy, dx, dy)
    if v < m:
        m = v
    v = _pt_seg_dist2(cx, cy, ax, ay, bx, by)
    if v < m:
        m = v
    v = _pt_seg_dist2(dx, dy, ax, ay, bx, by)
    if v < m:
        m = v
    return m


@nrt_free
def seg_seg_dist(ax, ay, bx, by, cx, cy, dx, dy):
    """Distance between segments AB and CD (0 when they cross or touch)."""
    return math.sqrt(_seg_seg_dist2(ax, ay, bx, by, cx, cy, dx, dy))
