"""Numba kernels for exact distances from a point or a segment to a filled ellipse.

The point distance is Eberly's robust root finding on the first-quadrant reduction; the
segment distance picks the single candidate that decides it (an end or a tangent foot)
and falls back to the exhaustive minimum where rounding could sway that choice.
"""
from __future__ import annotations

import math

import numpy as np

from handopt.families.serial.kernels.segments import pt_seg_dist
from handopt.jit import kernel, nrt_free

__all__ = ["point_ellipse_dist", "seg_ellipse_dist"]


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
