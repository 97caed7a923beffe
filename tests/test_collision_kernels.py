"""The serial collision kernels against exact geometry: the decide-only penetration tests,
distances with skipped edges and ends, near-tangent ellipse segments, and axis-parallel
polygons packed as boxes (docs/model.md §3)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from object_cases import ELLIPSES, POLY_IDS, ellipse_shape, rng, sample_segments, shapely_poly

from handopt.objects import builtin


# ------------------------------------------- the collision kernels' decide-only mode
@pytest.mark.parametrize("oid", ["T7", "T8", "T9", "T10", "tilted", "flat"])
def test_decide_mode_agrees_with_exact_comparison(oid):
    """The kernels' penetration tests may stop at a bound (ellipses: the scaled-ellipse
    sandwich; polygons: the first boundary distance below r); the decision must be the one
    the exact distance gives, including thresholds a hair either side of the distance."""
    from handopt.families.serial.kernels.geometry import shape_segment_distance
    from handopt.families.serial.packing import pack_shape
    named = dict((n, s) for n, s in ELLIPSES if s is not None)
    s = named[oid] if oid in named else builtin(oid)
    packed = pack_shape(s)
    P0, P1 = sample_segments(s, 600, seed=13)
    r = rng(3)
    n_near = 0
    for p0, p1 in zip(P0, P1):
        d = shape_segment_distance(*packed, p0[0], p0[1], p1[0], p1[1], 0.0, False)
        cands = [r.uniform(0, 0.02), d, np.nextafter(d, 1.0), np.nextafter(d, 0.0), d * (1 + 1e-7),
                 d * (1 - 1e-7), d * 1.3, d * 0.7]
        for thr in cands:
            if thr < 0:
                continue
            got = shape_segment_distance(*packed, p0[0], p0[1], p1[0], p1[1], thr, True)
            assert (got < thr) == (d < thr), (p0, p1, thr, d, got)
            n_near += abs(thr - d) < 1e-6 * max(d, 1e-3)
    assert n_near > 1000


@pytest.mark.parametrize("oid", POLY_IDS)
def test_polygon_segment_distance_with_skipped_edges(oid):
    """seg_polygon_dist skips edges by their bounding boxes: the exact distance must still
    be shapely's, and a deciding call that answers "not below r" must return a lower
    bound of the distance (the bisection's Lipschitz steps rely on it)."""
    from handopt.families.serial.kernels.geometry import seg_polygon_dist
    s = builtin(oid)
    poly = shapely_poly(s)
    verts = np.ascontiguousarray(s.polygons[0], dtype=float)
    P0, P1 = sample_segments(s, 800, seed=17)
    r = rng(5)
    skipped_some = False
    for p0, p1 in zip(P0, P1):
        d = seg_polygon_dist(p0[0], p0[1], p1[0], p1[1], verts, 0, len(verts))
        seg = shapely.LineString([p0, p1]) if np.any(p0 != p1) else shapely.Point(p0)
        assert abs(d - poly.distance(seg)) <= 1e-12
        for thr in (r.uniform(0.0, 0.02), 0.005, d * (1 - 1e-7), d * 1.3):
            got = seg_polygon_dist(p0[0], p0[1], p1[0], p1[1], verts, 0, len(verts), thr)
            assert (got < thr) == (d < thr)
            if got >= thr:
                assert got <= d * (1 + 1e-12)
                skipped_some |= got < d * (1 - 1e-9)
    assert skipped_some  # some deciding calls did stop at a box bound


@pytest.mark.parametrize("name,shape", ELLIPSES, ids=[e[0] for e in ELLIPSES])
def test_ellipse_segment_distance_with_skipped_ends(name, shape):
    """seg_ellipse_dist measures one candidate, chosen by convexity (an interior
    tangent-parallel point, or one end): the exact distance must equal, bit for bit, the
    minimum over both ends and both interior candidates (a wrong choice would return a
    farther candidate, or a near-side tangent point of a line that meets the ellipse)."""
    from handopt.families.serial.kernels.ellipses import point_ellipse_dist, seg_ellipse_dist
    s = ellipse_shape(name, shape)
    cx, cy, a, b, ang = s.ellipses[0]
    c, sn = math.cos(ang), math.sin(ang)
    P0, P1 = sample_segments(s, 600, seed=23)
    skipped = 0
    for p0, p1 in zip(P0, P1):
        got = seg_ellipse_dist(p0[0], p0[1], p1[0], p1[1], cx, cy, a, b, ang)
        if got == 0.0:
            continue
        ends = []
        for px, py in (p0, p1):
            u, v = c * (px - cx) + sn * (py - cy), -sn * (px - cx) + c * (py - cy)
            ends.append((u, v, point_ellipse_dist(u, v, a, b)))
        (x0, y0, d0), (x1, y1, d1) = ends
        full = min(d0, d1)
        dx, dy = x1 - x0, y1 - y0
        dd = dx * dx + dy * dy
        if dd > 0.0:
            base = math.atan2(-b * dx, a * dy)
            for k in range(2):
                ex, ey = a * math.cos(base + k * math.pi), b * math.sin(base + k * math.pi)
                t = ((ex - x0) * dx + (ey - y0) * dy) / dd
                if 0.0 <= t <= 1.0:
                    full = min(full, math.hypot(x0 + t * dx - ex, y0 + t * dy - ey))
        assert got == full
        skipped += full < min(d0, d1) * (1 - 1e-6)  # an end could be skipped
    assert skipped > 10


@pytest.mark.parametrize("name,shape", ELLIPSES, ids=[e[0] for e in ELLIPSES])
def test_ellipse_segment_distance_near_tangent(name, shape):
    """Long segments that graze the ellipse (within 0–1e-15 m of a tangent line, touching
    point inside the segment) are that close to it. Rounding sways the test of whether
    such a line meets the ellipse; a wrong choice returns an end's distance (mm)."""
    from handopt.families.serial.kernels.ellipses import seg_ellipse_dist
    s = ellipse_shape(name, shape)
    cx, cy, a, b, ang = s.ellipses[0]
    c, sn = math.cos(ang), math.sin(ang)
    for u0 in rng(29).uniform(0.0, 2.0 * math.pi, 3000):
        p = np.array([a * math.cos(u0), b * math.sin(u0)])
        t = np.array([-a * math.sin(u0), b * math.cos(u0)])
        t /= np.linalg.norm(t)
        nrm = np.array([t[1], -t[0]]) * (1.0 if t[1] * p[0] - t[0] * p[1] >= 0.0 else -1.0)
        for gap in (0.0, 1e-17, 1e-16, 1e-15):
            ends = [p + gap * nrm - 0.03 * t, p + gap * nrm + 0.05 * t]
            w = [(cx + c * q[0] - sn * q[1], cy + sn * q[0] + c * q[1]) for q in ends]
            d = seg_ellipse_dist(w[0][0], w[0][1], w[1][0], w[1][1], cx, cy, a, b, ang)
            assert d <= gap + 1e-13, (u0, gap, d)


# ------------------------------------------------------- axis-parallel polygons as boxes
@pytest.mark.parametrize("oid,n_boxes", [("T3", 1), ("T4", 1), ("T9", 2), ("T10", 2), ("T5", 0), ("T6", 0)])
@pytest.mark.parametrize("mirror", [False, True])
def test_pack_shape_splits_axis_parallel_polygons_into_boxes(oid, n_boxes, mirror):
    """The L and the T become two boxes each, the rectangles one, other polygons stay;
    the pieces' union is the (mirrored) polygon, and every piece is seen as a box."""
    from handopt.families.serial.kernels.geometry import _is_box
    from handopt.families.serial.packing import pack_shape
    s = builtin(oid)
    verts, offs = pack_shape(s, mirror=mirror)[3:5]
    pieces = [verts[offs[i]:offs[i + 1]] for i in range(len(offs) - 1)]
    boxes = [_is_box(verts, offs[i], offs[i + 1]) for i in range(len(offs) - 1)]
    assert sum(boxes) == n_boxes and (n_boxes == 0 or all(boxes))
    union = shapely.union_all([shapely.Polygon(p) for p in pieces])
    want = shapely.Polygon(np.asarray(s.polygons[0]) * ([-1.0, 1.0] if mirror else [1.0, 1.0]))
    assert union.symmetric_difference(want).area < 1e-15
    assert sum(shapely.Polygon(p).area for p in pieces) == pytest.approx(want.area, rel=1e-12)  # no overlaps


def test_rectilinear_pieces_of_a_u_shape_merge_slabs():
    """A U: three horizontal slabs; the two arms run through two of them and are one box
    each, the base is the third."""
    from handopt.families.serial.packing import _rectilinear_pieces
    u = np.array([[0, 0], [3, 0], [3, 3], [2, 3], [2, 1], [1, 1], [1, 2], [1, 3], [0, 3]], float)
    verts, offs = _rectilinear_pieces(u, np.array([0, len(u)]))
    boxes = sorted(tuple(verts[offs[i]:offs[i + 1]].min(0)) + tuple(verts[offs[i]:offs[i + 1]].max(0))
                   for i in range(len(offs) - 1))
    assert boxes == [(0.0, 0.0, 3.0, 1.0), (0.0, 1.0, 1.0, 3.0), (2.0, 1.0, 3.0, 3.0)]


@pytest.mark.parametrize("oid", ["T3", "T4", "T9", "T10"])
def test_box_segment_distance_matches_shapely_and_its_bound(oid):
    """seg_box_dist is the exact distance (shapely's) to the filled box, 0 when the segment
    meets it, and with ``skip_above`` below the bounding-box gap it returns that gap: a
    lower bound of the distance, above ``skip_above``."""
    from handopt.families.serial.kernels.geometry import seg_box_dist
    from handopt.families.serial.packing import pack_shape
    s = builtin(oid)
    verts, offs = pack_shape(s)[3:5]
    r = rng(29)
    skipped = met = 0
    for i in range(len(offs) - 1):
        x0, y0 = verts[offs[i]:offs[i + 1]].min(0)
        x1, y1 = verts[offs[i]:offs[i + 1]].max(0)
        box = shapely.box(x0, y0, x1, y1)
        P0, P1 = sample_segments(s, 700, seed=31 + i)
        for p0, p1 in zip(P0, P1):
            d = seg_box_dist(p0[0], p0[1], p1[0], p1[1], x0, y0, x1, y1)
            seg = shapely.LineString([p0, p1]) if np.any(p0 != p1) else shapely.Point(p0)
            assert abs(d - box.distance(seg)) <= 1e-12
            met += d == 0.0
            lim = r.uniform(0.0, 0.03)
            got = seg_box_dist(p0[0], p0[1], p1[0], p1[1], x0, y0, x1, y1, lim)
            assert got == d or (lim < got <= d * (1 + 1e-12))
            skipped += got != d
    assert met > 50 and skipped > 50
