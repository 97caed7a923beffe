"""Numba geometry kernels: distance from a segment to a packed object shape.

A *packed shape* is the tuple ``(circles, ellipses, capsules, poly_vertices,
poly_offsets)`` of float64/int64 arrays in the object's own frame (centroid at the
origin), as :class:`handopt.objects.Shape` stores them (axis-parallel polygons split into
boxes, see :func:`handopt.families.serial.packing.pack_shape`). All distances are exact
(no polygonal approximation of curves), which the reference evaluator checks.

This module holds the polygon and box distances and :func:`shape_segment_distance`,
which takes the minimum over a shape's primitives. The point and segment kernels live in
:mod:`~handopt.families.serial.kernels.segments`, the ellipse kernels in
:mod:`~handopt.families.serial.kernels.ellipses` and the packing in
:mod:`handopt.families.serial.packing`.
"""
from __future__ import annotations

import math

import numpy as np

from handopt.families.serial.kernels.ellipses import _seg_ellipse_dist
from handopt.families.serial.kernels.segments import _cross, _pt_seg_dist2, pt_seg_dist, seg_seg_dist
from handopt.jit import kernel, nrt_free

__all__ = ["shape_segment_distance", "seg_box_dist", "seg_polygon_dist"]


@nrt_free
def _point_in_polygon(px, py, verts, start, end):
    inside = False
    j = end - 1
    for i in range(start, end):
        xi = verts[i, 0]
        yi = verts[i, 1]
        xj = verts[j, 0]
        yj = verts[j, 1]
        if (yi > py) != (yj > py):
            xint = xi + (py - yi) * (xj - xi) / (yj - yi)
            if px < xint:
                inside = not inside
        j = i
    return inside


@nrt_free
def seg_polygon_dist(ax, ay, bx, by, verts, start, end, decide_at=-1.0):
    """Distance from segment AB to a filled simple polygon; 0 when they meet.

    One pass over the edges: the crossing test, A's point-in-polygon parity, and the
    squared distances A–edge, B–edge, vertex–AB (each vertex once). With ``decide_at``
    = r ≥ 0 only the comparison with r is wanted: the pass stops at the first boundary
    distance below r (the filled polygon is at least as near), and a value ≥ r may be a
    lower bound of the distance instead of the distance.

    An edge whose bounding box is farther from AB's than the nearest edge so far (or, when
    deciding, than r) is skipped after its parity step: the gap between the boxes is a
    lower bound of its distance. The margin keeps the exact minimum bit for bit the same
    (a skipped edge's computed distance could not have been below it).
    """
    stop2 = decide_at * decide_at * (1.0 - 1e-12) if decide_at >= 0.0 else -1.0  # sqrt stays below r
    exact = stop2 < 0.0
    inside = False
    m = np.inf
    gap = np.inf  # least box gap² of the skipped edges: with m, a lower bound when deciding
    sx0 = min(ax, bx)
    sx1 = max(ax, bx)
    sy0 = min(ay, by)
    sy1 = max(ay, by)
    j = end - 1
    for i in range(start, end):
        xi = verts[i, 0]
        yi = verts[i, 1]
        xj = verts[j, 0]
        yj = verts[j, 1]
        if (yi > ay) != (yj > ay):
            if ax < xi + (ay - yi) * (xj - xi) / (yj - yi):
                inside = not inside
        gx = max(min(xi, xj) - sx1, sx0 - max(xi, xj), 0.0)
        gy = max(min(yi, yj) - sy1, sy0 - max(yi, yj), 0.0)
        g2 = gx * gx + gy * gy
        lim = m if exact else stop2  # when deciding, m ≥ stop2 here (else it returned)
        if g2 > lim * (1.0 + 1e-9) + 1e-24:
            if g2 < gap:
                gap = g2
            j = i
            continue
        d1 = _cross(xj, yj, xi, yi, ax, ay)
        d2 = _cross(xj, yj, xi, yi, bx, by)
        d3 = _cross(ax, ay, bx, by, xj, yj)
        d4 = _cross(ax, ay, bx, by, xi, yi)
        if d1 * d2 < 0.0 and d3 * d4 < 0.0:
            return 0.0
        v = _pt_seg_dist2(ax, ay, xj, yj, xi, yi)
        if v < m:
            m = v
        v = _pt_seg_dist2(bx, by, xj, yj, xi, yi)
        if v < m:
            m = v
        v = _pt_seg_dist2(xi, yi, ax, ay, bx, by)
        if v < m:
            m = v
        if m < stop2:
            return math.sqrt(m)
        j = i
    if inside or m == 0.0:
        return 0.0
    if stop2 >= 0.0 and gap < m:
        m = gap
    return math.sqrt(m)


@nrt_free
def seg_box_dist(ax, ay, bx, by, x0, y0, x1, y1, skip_above=np.inf):
    """Distance from segment AB to the filled box [x0, x1] × [y0, y1]; 0 when they meet.

    When the gap between the bounding boxes exceeds ``skip_above`` (m), that gap is
    returned instead: a lower bound of the distance, also above ``skip_above``.
    """
    sx0 = min(ax, bx)
    sx1 = max(ax, bx)
    sy0 = min(ay, by)
    sy1 = max(ay, by)
    gx = max(x0 - sx1, sx0 - x1, 0.0)
    gy = max(y0 - sy1, sy0 - y1, 0.0)
    g2 = gx * gx + gy * gy
    if g2 > skip_above * skip_above:
        return math.sqrt(g2)
    if g2 == 0.0:  # the boxes overlap: AB meets the box unless its line separates them
        c0 = _cross(ax, ay, bx, by, x0, y0)
        c1 = _cross(ax, ay, bx, by, x1, y0)
        c2 = _cross(ax, ay, bx, by, x1, y1)
        c3 = _cross(ax, ay, bx, by, x0, y1)
        if not ((c0 > 0.0 and c1 > 0.0 and c2 > 0.0 and c3 > 0.0) or
                (c0 < 0.0 and c1 < 0.0 and c2 < 0.0 and c3 < 0.0)):
            return 0.0
    # Disjoint convex sets are nearest at a vertex of one: an end of AB, or a corner,
    # and a corner only where part of AB lies beyond both of its sides.
    ex = max(x0 - ax, ax - x1, 0.0)
    ey = max(y0 - ay, ay - y1, 0.0)
    m = ex * ex + ey * ey
    ex = max(x0 - bx, bx - x1, 0.0)
    ey = max(y0 - by, by - y1, 0.0)
    v = ex * ex + ey * ey
    if v < m:
        m = v
    if sx0 < x0:
        m = _corners(x0, y0, y1, sy0 < y0, sy1 > y1, ax, ay, bx, by, m)
    if sx1 > x1:
        m = _corners(x1, y0, y1, sy0 < y0, sy1 > y1, ax, ay, bx, by, m)
    return math.sqrt(m)


@kernel(inline="always")
def _corners(cx, y0, y1, below, above, ax, ay, bx, by, m):
    """m lowered to the squared distances from AB to the corners (cx, y0) when ``below``
    and (cx, y1) when ``above``."""
    if below:
        v = _pt_seg_dist2(cx, y0, ax, ay, bx, by)
        if v < m:
            m = v
    if above:
        v = _pt_seg_dist2(cx, y1, ax, ay, bx, by)
        if v < m:
            m = v
    return m


@kernel(inline="always")
def _is_box(verts, start, end):
    """Whether polygon ``verts[start:end]`` is an axis-aligned box: four vertices whose
    edges alternate horizontal, vertical, starting with a horizontal one."""
    return (end - start == 4 and verts[start, 1] == verts[start + 1, 1] and verts[start + 1, 0] == verts[start + 2, 0]
            and verts[start + 2, 1] == verts[start + 3, 1] and verts[start + 3, 0] == verts[start, 0])


@nrt_free
def shape_segment_distance(circles, ellipses, capsules, verts, offs, ax, ay, bx, by, stop_below,
                           decide=False):
    """Distance from segment AB (object frame) to the union; may stop early.

    Returns as soon as a primitive closer than ``stop_below`` is found (the exact
    minimum is only needed above that threshold). With ``decide`` only the comparison
    with ``stop_below`` is wanted, and the value may be a bound on the same side of it.
    A box no nearer by its bounding-box gap than the minimum so far is not measured.
    """
    m = np.inf
    for i in range(circles.shape[0]):
        v = pt_seg_dist(circles[i, 0], circles[i, 1], ax, ay, bx, by) - circles[i, 2]
        if v < 0.0:
            v = 0.0
        if v < m:
            m = v
            if m < stop_below:
                return m
    for i in range(capsules.shape[0]):
        v = (seg_seg_dist(ax, ay, bx, by, capsules[i, 0], capsules[i, 1], capsules[i, 2], capsules[i, 3])
             - capsules[i, 4])
        if v < 0.0:
            v = 0.0
        if v < m:
            m = v
            if m < stop_below:
                return m
    for i in range(offs.shape[0] - 1):
        st = offs[i]
        if _is_box(verts, st, offs[i + 1]):
            v = seg_box_dist(ax, ay, bx, by, min(verts[st, 0], verts[st + 2, 0]), min(verts[st, 1], verts[st + 2, 1]),
                             max(verts[st, 0], verts[st + 2, 0]), max(verts[st, 1], verts[st + 2, 1]),
                             stop_below if decide else m)
        else:
            v = seg_polygon_dist(ax, ay, bx, by, verts, offs[i], offs[i + 1], stop_below if decide else -1.0)
        if v < m:
            m = v
            if m < stop_below:
                return m
    for i in range(ellipses.shape[0]):
        v = _seg_ellipse_dist(ax, ay, bx, by, ellipses[i, 0], ellipses[i, 1], ellipses[i, 2], ellipses[i, 3],
                              ellipses[i, 5], ellipses[i, 6], stop_below if decide else -1.0)
        if v < m:
            m = v
            if m < stop_below:
                return m
    return m
