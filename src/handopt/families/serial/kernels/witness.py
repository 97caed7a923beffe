"""Distance from a segment to a packed object with its gradient in the segment's ends.

For a segment AB clear of the object (distance d > 0) the distance is attained at witness
points: X = A + t·(B − A) on the segment and Y on the object, with unit normal
n = (X − Y)/|X − Y|. Then ∂d/∂A = (1 − t)·n and ∂d/∂B = t·n (the envelope theorem: the
witness pair is a minimiser). Disjoint segments and polygons are nearest at an end point
of one of them, so every candidate pair is a point and a segment, whose witness is a
projection. Ellipses return ``False`` (the caller differences the distance instead).
Used by :mod:`handopt.families.serial.kernels.gradients`.
"""
from __future__ import annotations

import math

import numpy as np

from handopt.families.serial.kernels.ellipses import _seg_ellipse_dist
from handopt.families.serial.kernels.segments import _pt_seg_proj
from handopt.jit import nrt_free

__all__ = ["segment_witness"]


@nrt_free
def _seg_pair(ax, ay, bx, by, cx, cy, dx, dy, best, out):
    """Lower ``best`` (squared) to the nearest of AB's ends to CD and CD's ends to AB, with
    ``out`` = (t on AB, witness on the object x, y); returns the new best."""
    t, v = _pt_seg_proj(ax, ay, cx, cy, dx, dy)
    if v < best:
        best = v
        out[0] = 0.0
        out[1] = cx + t * (dx - cx)
        out[2] = cy + t * (dy - cy)
    t, v = _pt_seg_proj(bx, by, cx, cy, dx, dy)
    if v < best:
        best = v
        out[0] = 1.0
        out[1] = cx + t * (dx - cx)
        out[2] = cy + t * (dy - cy)
    t, v = _pt_seg_proj(cx, cy, ax, ay, bx, by)
    if v < best:
        best = v
        out[0] = t
        out[1] = cx
        out[2] = cy
    t, v = _pt_seg_proj(dx, dy, ax, ay, bx, by)
    if v < best:
        best = v
        out[0] = t
        out[1] = dx
        out[2] = dy
    return best


@nrt_free
def segment_witness(circ, ell, cap, verts, offs, ax, ay, bx, by, out):
    """Distance (m) from segment AB (object frame) to the object, when the segment is clear
    of it, and its gradient: ``out[3:7]`` = ∂d/∂(ax, ay, bx, by) (object frame).

    Returns (d, ok); ok False when an ellipse is nearest (no witness here) or when the
    segment meets the object (d = 0 has no gradient). ``out`` (10,) also holds the witness
    (t, Yx, Yy) in ``out[0:3]``; ``out[7:10]`` is workspace.
    """
    best = np.inf  # squared distance to the object's boundary features, radius added below
    rad = 0.0
    w = out[7:10]
    for i in range(circ.shape[0]):
        t, v = _pt_seg_proj(circ[i, 0], circ[i, 1], ax, ay, bx, by)
        dv = math.sqrt(v) - circ[i, 2]
        cur = math.sqrt(best) - rad if best < np.inf else np.inf
        if dv < cur:
            best = v
            rad = circ[i, 2]
            out[0] = t
            out[1] = circ[i, 0]
            out[2] = circ[i, 1]
    for i in range(cap.shape[0]):
        v = _seg_pair(ax, ay, bx, by, cap[i, 0], cap[i, 1], cap[i, 2], cap[i, 3], np.inf, w)
        dv = math.sqrt(v) - cap[i, 4]
        cur = math.sqrt(best) - rad if best < np.inf else np.inf
        if dv < cur:
            best = v
            rad = cap[i, 4]
            out[0] = w[0]
            out[1] = w[1]
            out[2] = w[2]
    for p in range(offs.shape[0] - 1):
        st = offs[p]
        en = offs[p + 1]
        v = np.inf
        j = en - 1
        for i in range(st, en):
            v = _seg_pair(ax, ay, bx, by, verts[j, 0], verts[j, 1], verts[i, 0], verts[i, 1], v, w)
            j = i
        dv = math.sqrt(v)
        cur = math.sqrt(best) - rad if best < np.inf else np.inf
        if dv < cur:
            best = v
            rad = 0.0
            out[0] = w[0]
            out[1] = w[1]
            out[2] = w[2]
    d = math.sqrt(best) - rad if best < np.inf else np.inf
    for i in range(ell.shape[0]):
        de = _seg_ellipse_dist(ax, ay, bx, by, ell[i, 0], ell[i, 1], ell[i, 2], ell[i, 3], ell[i, 5], ell[i, 6], -1.0)
        if de <= d:
            return de, False
    if not (d > 0.0) or best == 0.0:
        return d, False
    t = out[0]
    ln = math.sqrt(best)
    nx = (ax + t * (bx - ax) - out[1]) / ln
    ny = (ay + t * (by - ay) - out[2]) / ln
    out[3] = (1.0 - t) * nx
    out[4] = (1.0 - t) * ny
    out[5] = t * nx
    out[6] = t * ny
    return d, True
