"""Numba geometry kernels: distance from a segment to a packed object shape.

A *packed shape* is the tuple ``(circles, ellipses, capsules, poly_vertices,
poly_offsets)`` of float64/int64 arrays in the object's own frame (centroid at the
origin), as :class:`handopt.objects.Shape` stores them (axis-parallel polygons split into
boxes, see :func:`pack_shape`). All distances are exact (no
polygonal approximation of curves), which the reference evaluator checks.
"""
from __future__ import annotations

import math

import numpy as np

from handopt.jit import kernel, nrt_free

__all__ = ["pack_shape", "shape_segment_distance", "pt_seg_dist", "seg_seg_dist", "seg_box_dist"]


def pack_shape(shape, mirror: bool = False) -> tuple:
    """The numba-ready arrays of ``shape``; ``mirror=True`` reflects x → −x.

    Mirroring keeps polygons counter-clockwise by reversing their vertex order. Ellipse
    rows are (cx, cy, a, b, angle, cos angle, sin angle). A polygon whose edges are all
    axis-parallel (the L, the T, the rectangles) is stored as the axis-aligned boxes whose
    union it is, each as a 4-vertex polygon starting with a horizontal edge, which
    :func:`shape_segment_distance` measures with :func:`seg_box_dist`.
    """
    circles = np.array(shape.circles, dtype=np.float64).reshape(-1, 3).copy()
    ellipses = np.array(shape.ellipses, dtype=np.float64).reshape(-1, 5).copy()
    capsules = np.array(shape.capsules, dtype=np.float64).reshape(-1, 5).copy()
    verts = np.array(shape.poly_vertices, dtype=np.float64).reshape(-1, 2).copy()
    offs = np.array(shape.poly_offsets, dtype=np.int64).reshape(-1).copy()
    if offs.size == 0:
        offs = np.zeros(1, dtype=np.int64)
    verts, offs = _rectilinear_pieces(verts, offs)
    if mirror:
        circles[:, 0] *= -1
        ellipses[:, 0] *= -1
        ellipses[:, 4] *= -1
        capsules[:, [0, 2]] *= -1
        verts[:, 0] *= -1
        for i in range(len(offs) - 1):
            verts[offs[i]:offs[i + 1]] = verts[offs[i]:offs[i + 1]][::-1].copy()
    # columns 5, 6: cos and sin of the ellipse's angle, once here rather than per call
    # (math's, the same libm functions the kernels call)
    trig = np.array([[math.cos(e[4]), math.sin(e[4])] for e in ellipses], dtype=np.float64).reshape(-1, 2)
    ellipses = np.hstack([ellipses, trig])
    return (np.ascontiguousarray(circles), np.ascontiguousarray(ellipses),
            np.ascontiguousarray(capsules), np.ascontiguousarray(verts), offs)


def _rectilinear_pieces(verts, offs):
    """Polygons whose edges are all axis-parallel, as the union of axis-aligned rectangles
    (horizontal slabs, merged upward where the x-intervals agree); others unchanged."""
    out, starts = [], [0]
    for i in range(len(offs) - 1):
        poly = verts[offs[i]:offs[i + 1]]
        nxt = np.roll(poly, -1, axis=0)
        if not np.all((poly[:, 0] == nxt[:, 0]) | (poly[:, 1] == nxt[:, 1])):
            out.append(poly)
            starts.append(starts[-1] + len(poly))
            continue
        ys = np.unique(poly[:, 1])
        rects = []  # [x0, x1, y0, y1]
        for y0, y1 in zip(ys[:-1], ys[1:]):
            ym = 0.5 * (y0 + y1)
            xs = sorted(poly[k, 0] for k in range(len(poly))
                        if (poly[k, 1] > ym) != (nxt[k, 1] > ym) and poly[k, 0] == nxt[k, 0])
            for x0, x1 in zip(xs[0::2], xs[1::2]):
                for r in rects:
                    if r[0] == x0 and r[1] == x1 and r[3] == y0:
                        r[3] = y1
                        break
                else:
                    rects.append([x0, x1, y0, y1])
        for x0, x1, y0, y1 in rects:
            out.append(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]))
            starts.append(starts[-1] + 4)
    if not out:
        return verts, offs
    return np.ascontiguousarray(np.concatenate(out)), np.array(starts, dtype=np.int64)


@kernel(inline="always")
def _pt_seg_dist2(px, py, ax, ay, bx, by):
    """Squared distance from P to segment AB (minima are taken on squares, one sqrt last)."""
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
    return ex * ex + ey * ey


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


@nrt_free
def _ellipse_root(r0, z0, z1, g):
    """Root s of F(s) = (n0/(s+r0))² + (z1/(s+1))² − 1 in Eberly's bracket.

    F is convex and decreasing on the bracket, so Newton started at the left end (where
    F ≥ 0) climbs monotonically to the root; a step leaving the bracket, or a stall, falls
    back to bisection. Converges to the last bit in a handful of steps, where plain
    bisection needs about sixty.
    """
    n0 = r0 * z0
    lo = z1 - 1.0
    hi = 0.0 if g < 0.0 else math.hypot(n0, z1) - 1.0
    s = lo
    if s + 1.0 <= 0.0:  # z1 below rounding: the pole at s = −1 is not a valid start
        s = 0.5 * (lo + hi)
    for _ in range(200):
        ratio0 = n0 / (s + r0)
        ratio1 = z1 / (s + 1.0)
        f = ratio0 * ratio0 + ratio1 * ratio1 - 1.0
        if f > 0.0:
            lo = s
        elif f < 0.0:
            hi = s
        else:
            return s
        df = -2.0 * (ratio0 * ratio0 / (s + r0) + ratio1 * ratio1 / (s + 1.0))
        t = s - f / df if df < 0.0 else 0.5 * (lo + hi)
        if not (lo < t < hi):
            t = 0.5 * (lo + hi)
            if t == lo or t == hi:
                break
        if t == s:
            break
        s = t
    return s


@nrt_free
def point_ellipse_dist(px, py, a, b):
    """Distance from (px, py) to the boundary of the axis-aligned ellipse x²/a²+y²/b²=1.

    Eberly's robust bisection on the first-quadrant reduction.
    """
    y0 = abs(px)
    y1 = abs(py)
    e0 = a
    e1 = b
    if e0 < e1:  # the method wants e0 ≥ e1
        e0, e1 = e1, e0
        y0, y1 = y1, y0
    if y1 > 0.0:
        if y0 > 0.0:
            z0 = y0 / e0
            z1 = y1 / e1
            g = z0 * z0 + z1 * z1 - 1.0
            if g != 0.0:
                r0 = (e0 / e1) * (e0 / e1)
                sbar = _ellipse_root(r0, z0, z1, g)
                x0 = r0 * y0 / (sbar + r0)
                x1 = y1 / (sbar + 1.0)
                return math.hypot(x0 - y0, x1 - y1)
            return 0.0
        return abs(y1 - e1)
    numer0 = e0 * y0
    denom0 = e0 * e0 - e1 * e1
    if numer0 < denom0:
        xde0 = numer0 / denom0
        x0 = e0 * xde0
        x1 = e1 * math.sqrt(max(0.0, 1.0 - xde0 * xde0))
        return math.hypot(x0 - y0, x1)
    return abs(y0 - e0)


@nrt_free
def seg_ellipse_dist(ax, ay, bx, by, cx, cy, a, b, ang, decide_at=-1.0):
    """Distance from segment AB to a (filled) ellipse; 0 when they meet.

    With ``decide_at`` = r ≥ 0 only the comparison with r is wanted: the result may then
    be a bound on the distance on the same side of r (cheap when the segment is clearly
    nearer or farther than r).
    """
    return _seg_ellipse_dist(ax, ay, bx, by, cx, cy, a, b, math.cos(ang), math.sin(ang), decide_at)


@nrt_free
def _seg_ellipse_dist(ax, ay, bx, by, cx, cy, a, b, c, s, decide_at):
    """:func:`seg_ellipse_dist` with the ellipse's angle given by its cosine and sine."""
    # into the ellipse frame
    x0 = c * (ax - cx) + s * (ay - cy)
    y0 = -s * (ax - cx) + c * (ay - cy)
    x1 = c * (bx - cx) + s * (by - cy)
    y1 = -s * (bx - cx) + c * (by - cy)
    # affine image of the ellipse is the unit disc: meeting is preserved exactly
    rho = pt_seg_dist(0.0, 0.0, x0 / a, y0 / b, x1 / a, y1 / b)
    if rho <= 1.0:
        return 0.0
    if decide_at >= 0.0:
        # The segment's nearest point in the affine frame lies on the ellipse scaled by
        # rho, and E ⊕ (rho−1)·min(a,b)·disc ⊆ rho·E: the distance lies in
        # [(rho−1)·min(a,b), (rho−1)·max(a,b)]. Margins keep float error out of the decision.
        lo = (rho - 1.0) * min(a, b)
        if lo > decide_at * (1.0 + 1e-9) + 1e-18:
            return lo
        hi = (rho - 1.0) * max(a, b)
        if hi < decide_at * (1.0 - 1e-9) - 1e-18:
            return hi
    # The distance to a convex set is convex along the segment, so one candidate decides:
    # the point of the ellipse nearest the segment's line when the line misses the
    # ellipse and that point's foot lies on the segment, else the end toward that foot
    # (or toward the chord, when the line meets the ellipse beyond the segment). Where
    # rounding could sway that choice (a line within 1e-9 of tangent, a foot or chord
    # within 1e-9 of an end) the exhaustive minimum over all candidates decides instead.
    dx = x1 - x0
    dy = y1 - y0
    dd = dx * dx + dy * dy
    if dd == 0.0:
        return point_ellipse_dist(x0, y0, a, b)
    du = dx / a
    dv = dy / b
    # parameter of the affine line's point nearest the centre: inside the chord when the
    # line meets the disc, so beyond [0, 1] (the segment itself misses it)
    tc = -((x0 / a) * du + (y0 / b) * dv) / (du * du + dv * dv)
    nx = -dy
    ny = dx
    off = nx * x0 + ny * y0  # the line is {p : n·p = off}
    flip = off < 0.0
    if flip:
        off = -off
    # support of the ellipse toward ±n: h = max n·e = sqrt(a² nx² + b² ny²)
    h = math.sqrt(a * a * nx * nx + b * b * ny * ny)
    margin = 1e-9
    if off > h * (1.0 + margin):  # the line misses the ellipse
        # its nearest point e = (a² nx, b² ny)/h is the tangent point on the line's side
        t, ex, ey = _tangent_foot(x0, y0, dx, dy, dd, a, b, math.atan2(-b * dx, a * dy) + (0.0 if flip else math.pi))
        if margin < t < 1.0 - margin:
            return math.hypot(x0 + t * dx - ex, y0 + t * dy - ey)
        tc = t  # the minimum along the line lies beyond an end, as the chord does below
    elif not off < h * (1.0 - margin):  # tangent within rounding
        return _seg_ellipse_exhaustive(x0, y0, x1, y1, a, b)
    if tc < -margin:
        return point_ellipse_dist(x0, y0, a, b)
    if tc > 1.0 + margin:
        return point_ellipse_dist(x1, y1, a, b)
    return _seg_ellipse_exhaustive(x0, y0, x1, y1, a, b)


@kernel(inline="always")
def _tangent_foot(x0, y0, dx, dy, dd, a, b, u):
    """(t, ex, ey): the ellipse point (a cos u, b sin u) and the parameter of its foot on
    the line (x0, y0) + t·(dx, dy); an interior candidate when 0 ≤ t ≤ 1."""
    ex = a * math.cos(u)
    ey = b * math.sin(u)
    return ((ex - x0) * dx + (ey - y0) * dy) / dd, ex, ey


@nrt_free
def _seg_ellipse_exhaustive(x0, y0, x1, y1, a, b):
    """Distance from segment (x0, y0)–(x1, y1) to the axis-aligned ellipse it misses: the
    minimum over both ends and both tangent-parallel interior points."""
    m = np.inf
    dx = x1 - x0
    dy = y1 - y0
    dd = dx * dx + dy * dy
    if dd > 0.0:
        base = math.atan2(-b * dx, a * dy)
        for k in range(2):
            t, ex, ey = _tangent_foot(x0, y0, dx, dy, dd, a, b, base + k * math.pi)
            if 0.0 <= t <= 1.0:
                v = math.hypot(x0 + t * dx - ex, y0 + t * dy - ey)
                if v < m:
                    m = v
    v = point_ellipse_dist(x0, y0, a, b)
    if v < m:
        m = v
    v = point_ellipse_dist(x1, y1, a, b)
    if v < m:
        m = v
    return m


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
        v = seg_seg_dist(ax, ay, bx, by, capsules[i, 0], capsules[i, 1], capsules[i, 2], capsules[i, 3]) - capsules[i, 4]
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
