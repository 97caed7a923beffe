"""Packing of a :class:`handopt.objects.Shape` into the arrays the serial family's numba
kernels read.

A *packed shape* is the tuple ``(circles, ellipses, capsules, poly_vertices,
poly_offsets)`` of float64/int64 arrays in the object's own frame (centroid at the
origin). :func:`handopt.families.serial.kernels.geometry.shape_segment_distance`
measures segments against it.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["pack_shape"]


def pack_shape(shape, mirror: bool = False) -> tuple:
    """The numba-ready arrays of ``shape``; ``mirror=True`` reflects x → −x.

    Mirroring keeps polygons counter-clockwise by reversing their vertex order. Ellipse
    rows are (cx, cy, a, b, angle, cos angle, sin angle). A polygon whose edges are all
    axis-parallel (the L, the T, the rectangles) is stored as the axis-aligned boxes whose
    union it is, each as a 4-vertex polygon starting with a horizontal edge, which
    :func:`~handopt.families.serial.kernels.geometry.shape_segment_distance` measures with
    :func:`~handopt.families.serial.kernels.geometry.seg_box_dist`.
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
