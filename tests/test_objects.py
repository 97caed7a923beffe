"""Tests for handopt.objects: geometry against shapely / closed forms / brute force,
mass properties of the built-ins, moved(), dict round trips and direct construction
(object files: test_object_files.py)."""
from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
import shapely
from object_cases import ELLIPSES, MM, POLY_IDS, ellipse_shape, rng, sample_points, sample_segments, shapely_poly
from scipy.optimize import minimize, minimize_scalar

from handopt.objects import (
    BUILTIN_IDS,
    BUILTIN_NAMES,
    Shape,
    builtin,
    load_object_file,
    shape_from_dict,
)

CONFIGS = "configs/objects"


# ------------------------------------------------------------------ polygons vs shapely
@pytest.mark.parametrize("oid", POLY_IDS)
def test_polygon_sdf_matches_shapely(oid):
    s = builtin(oid)
    poly = shapely_poly(s)
    P = sample_points(s)
    inside = shapely.contains_xy(poly, P[:, 0], P[:, 1])
    dist_b = shapely.distance(poly.exterior, shapely.points(P))
    expected = np.where(inside, -dist_b, dist_b)
    np.testing.assert_allclose(s.sdf(P), expected, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(s.contains(P), inside)


@pytest.mark.parametrize("oid", POLY_IDS)
def test_polygon_segment_distance_matches_shapely(oid):
    s = builtin(oid)
    poly = shapely_poly(s)
    P0, P1 = sample_segments(s)
    lines = [shapely.LineString([a, b]) if np.any(a != b) else shapely.Point(a)
             for a, b in zip(P0, P1)]
    expected = shapely.distance(poly, np.array(lines, dtype=object))
    got = s.segment_distance(P0, P1)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    assert np.any(got == 0) and np.any(got > 0)


def test_polygon_sdf_grad_is_outward_unit_and_matches_finite_differences():
    s = builtin("T10")
    P = sample_points(s, 500, seed=3)
    G = s.sdf_grad(P)
    h = 1e-7
    fd = np.stack([(s.sdf(P + [h, 0]) - s.sdf(P - [h, 0])) / (2 * h),
                   (s.sdf(P + [0, h]) - s.sdf(P - [0, h])) / (2 * h)], axis=1)
    # skip points near the medial axis / corners, where the sdf is not differentiable
    ok = np.linalg.norm(fd, axis=1) > 0.999
    assert ok.sum() > 300
    np.testing.assert_allclose(G[ok], fd[ok], atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(G, axis=1), 1.0, atol=1e-12)


# --------------------------------------------------------- circles and capsules: closed forms
def _point_seg(P, A, B):
    AB = B - A
    L2 = np.sum(AB * AB, axis=-1)
    t = np.clip(np.sum((P - A) * AB, axis=-1) / np.where(L2 > 0, L2, 1), 0, 1)
    return np.linalg.norm(P - (A + t[..., None] * AB), axis=-1)


def test_circle_union_closed_forms():
    s = load_object_file(f"{CONFIGS}/pear.yaml")
    C = s.circles
    P = sample_points(s)
    expected = np.min([np.linalg.norm(P - c[:2], axis=1) - c[2] for c in C], axis=0)
    np.testing.assert_allclose(s.sdf(P), expected, atol=1e-15)
    P0, P1 = sample_segments(s)
    exp_seg = np.maximum(np.min([_point_seg(c[:2], P0, P1) - c[2] for c in C], axis=0), 0)
    np.testing.assert_allclose(s.segment_distance(P0, P1), exp_seg, atol=1e-15)
    G = s.sdf_grad(P)
    k = np.argmin([np.linalg.norm(P - c[:2], axis=1) - c[2] for c in C], axis=0)
    D = P - C[k, :2]
    np.testing.assert_allclose(G, D / np.linalg.norm(D, axis=1)[:, None], atol=1e-12)


def test_capsule_closed_forms():
    s = builtin("T8")
    a, b, r = s.capsules[0, :2], s.capsules[0, 2:4], s.capsules[0, 4]
    np.testing.assert_array_equal(s.capsules[0], [-25 * MM, 0, 25 * MM, 0, 15 * MM])
    P = sample_points(s)
    np.testing.assert_allclose(s.sdf(P), _point_seg(P, a, b) - r, atol=1e-15)
    P0, P1 = sample_segments(s)
    axis = shapely.LineString([a, b])
    lines = [shapely.LineString([p, q]) if np.any(p != q) else shapely.Point(p)
             for p, q in zip(P0, P1)]
    expected = np.maximum(shapely.distance(axis, np.array(lines, dtype=object)) - r, 0)
    np.testing.assert_allclose(s.segment_distance(P0, P1), expected, atol=1e-12)


# ------------------------------------------------------------- ellipses vs brute force
def _ellipse_param(e, t):
    cx, cy, a, b, ang = e
    X, Y = a * np.cos(t), b * np.sin(t)
    c, s = math.cos(ang), math.sin(ang)
    return np.stack([cx + c * X - s * Y, cy + s * X + c * Y], axis=-1)


def _brute_point_ellipse(e, p, n=20000):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    d = np.linalg.norm(_ellipse_param(e, t) - p, axis=1)
    k = int(np.argmin(d))
    dt = 2 * np.pi / n
    f = lambda u: float(np.linalg.norm(_ellipse_param(e, np.array(u)) - p))  # noqa: E731
    res = minimize_scalar(f, bounds=(t[k] - dt, t[k] + dt), method="bounded",
                          options={"xatol": 1e-14})
    return min(d[k], res.fun)


@pytest.mark.parametrize("name,shape", ELLIPSES, ids=[e[0] for e in ELLIPSES])
def test_ellipse_point_distance_matches_brute_force(name, shape):
    s = ellipse_shape(name, shape)
    e = s.ellipses[0]
    P = sample_points(s, 300, seed=5)
    P[:5] = [[0, 0], [e[0], e[1]], [s.L, 0], [0, 1e-3], [1e-3, 0]]  # axes / centre cases
    got = s.sdf(P)
    brute = np.array([_brute_point_ellipse(e, p) for p in P])
    c, sn = math.cos(e[4]), math.sin(e[4])
    D = P - e[:2]
    u, v = c * D[:, 0] + sn * D[:, 1], -sn * D[:, 0] + c * D[:, 1]
    inside = (u / e[2]) ** 2 + (v / e[3]) ** 2 < 1
    np.testing.assert_allclose(np.abs(got), brute, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(got < 0, inside)


def _brute_segment_ellipse(e, p0, p1):
    s = np.linspace(0, 1, 201)
    t = np.linspace(0, 2 * np.pi, 2000, endpoint=False)
    S = p0 + s[:, None] * (p1 - p0)
    E = _ellipse_param(e, t)
    D = np.linalg.norm(S[:, None, :] - E[None], axis=2)
    i, j = np.unravel_index(np.argmin(D), D.shape)
    f = lambda z: float(np.linalg.norm(p0 + z[0] * (p1 - p0) - _ellipse_param(e, np.array(z[1]))))  # noqa: E731
    res = minimize(f, [s[i], t[j]], bounds=[(0, 1), (t[j] - 0.01, t[j] + 0.01)],
                   method="L-BFGS-B", options={"ftol": 1e-16, "gtol": 1e-14})
    return min(D[i, j], res.fun), S


@pytest.mark.parametrize("name,shape", ELLIPSES, ids=[e[0] for e in ELLIPSES])
def test_ellipse_segment_distance_matches_brute_force(name, shape):
    s = ellipse_shape(name, shape)
    e = s.ellipses[0]
    P0, P1 = sample_segments(s, 150, seed=7)
    got = s.segment_distance(P0, P1)
    n_checked = 0
    for g, p0, p1 in zip(got, P0, P1):
        brute, S = _brute_segment_ellipse(e, p0, p1)
        inside_any = np.any(s.sdf(S) < 0)
        if g == 0:
            assert inside_any or brute < 1e-9
        else:
            assert not inside_any
            # the brute-force optimiser can stall in a wrong basin only on the high side
            assert g <= brute + 1e-12
            if brute > 1e-6:
                n_checked += 1
                assert abs(g - brute) < 1e-9
    assert n_checked > 30 and np.any(got == 0)


def test_ellipse_segment_tangent_parallel_minimum():
    s = builtin("T7")  # semi-axes 35 mm, 20 mm
    p0, p1 = np.array([[-0.1, 0.03]]), np.array([[0.1, 0.03]])
    d = s.segment_distance(p0, p1)[0]
    assert d == pytest.approx(0.01, abs=1e-15)
    assert not s.capsule_collides(p0, p1, d)[0]
    assert s.capsule_collides(p0, p1, np.nextafter(d, 1.0))[0]
    # tilted segment whose closest point is interior: compare with brute force
    q0, q1 = np.array([[-0.09, 0.01]]), np.array([[0.05, 0.06]])
    brute, _ = _brute_segment_ellipse(s.ellipses[0], q0[0], q1[0])
    assert s.segment_distance(q0, q1)[0] == pytest.approx(brute, abs=1e-12)
    # on lines that meet the ellipse beyond the segment the nearer end decides, either way round
    for a, b in (([0.04, 0.0], [0.06, 0.0]), ([0.06, 0.0], [0.04, 0.0])):
        assert s.segment_distance(np.array([a]), np.array([b]))[0] == pytest.approx(0.005, abs=1e-15)
    r0, r1 = np.array([[0.0, 0.024]]), np.array([[0.0, 0.05]])  # along the minor axis
    assert s.segment_distance(r0, r1)[0] == pytest.approx(0.004, abs=1e-15)
    assert s.segment_distance(r1, r0)[0] == pytest.approx(0.004, abs=1e-15)


# ------------------------------------------------------------------- all built-ins
@pytest.mark.parametrize("oid", BUILTIN_IDS)
def test_segment_distance_nonnegative_and_zero_from_inside(oid):
    s = builtin(oid)
    P0, P1 = sample_segments(s, 800, seed=11)
    d = s.segment_distance(P0, P1)
    assert np.all(d >= 0)
    inside = s.contains(P0) | s.contains(P1)
    assert inside.any()
    assert np.all(d[inside] == 0)
    # a segment never gets closer than its own endpoints allow
    assert np.all(d <= np.maximum(s.sdf(P0), 0) + 1e-15)
    np.testing.assert_array_equal(s.capsule_collides(P0, P1, 0.004), d < 0.004)


def test_touching_capsule_is_not_penetrating():
    s = builtin("T3")
    p0, p1 = np.array([[-0.1, 0.03]]), np.array([[0.1, 0.03]])
    d = s.segment_distance(p0, p1)[0]
    assert d == pytest.approx(0.005, abs=1e-15)
    assert not s.capsule_collides(p0, p1, d)[0]
    assert s.capsule_collides(p0, p1, np.nextafter(d, 1.0))[0]


@pytest.mark.parametrize("oid", BUILTIN_IDS)
def test_centroid_at_origin_by_quadrature(oid):
    s = builtin(oid)
    n = 2000
    h = 2.2 * s.L / n
    x = -1.1 * s.L + (np.arange(n) + 0.5) * h + 0.1234 * h  # grid not aligned with edges
    X, Y = np.meshgrid(x, x, indexing="ij")
    P = np.stack([X.ravel(), Y.ravel()], axis=1)
    inside = s.contains(P)
    area = inside.sum() * h * h
    c = P[inside].mean(axis=0)
    assert abs(area - s.area) / s.area < 2e-3
    np.testing.assert_allclose(c, [0, 0], atol=0.5 * h)  # grid step ~0.06 mm
    assert s.centroid == (0.0, 0.0)


@pytest.mark.parametrize("oid", POLY_IDS)
def test_polygon_centroid_and_area_exact(oid):
    s = builtin(oid)
    poly = shapely_poly(s)
    np.testing.assert_allclose([poly.centroid.x, poly.centroid.y], [0, 0], atol=1e-15)
    assert s.area == pytest.approx(poly.area, rel=1e-13)


def test_builtin_areas_and_L():
    r3 = math.sqrt(3)
    areas = {"T1": math.pi * 25**2, "T2": math.pi * 40**2, "T3": 2500, "T4": 70 * 35,
             "T5": r3 / 4 * 3600, "T6": 1.5 * r3 * 625, "T7": math.pi * 35 * 20,
             "T8": 50 * 30 + math.pi * 225, "T9": 60 * 25 + 35 * 25, "T10": 60 * 20 + 40 * 20}
    for k, a in areas.items():
        assert builtin(k).area == pytest.approx(a * MM**2, rel=1e-12), k
    Ls = {"T1": 25, "T2": 40, "T3": 25 * math.sqrt(2), "T4": math.hypot(35, 17.5),
          "T5": 60 / r3, "T6": 25, "T7": 35, "T8": 40}
    for k, L in Ls.items():
        assert builtin(k).L == pytest.approx(L * MM, rel=1e-12), k
    # non-convex, by hand: the L's centroid is (c, c) from its corner, c = Σ A·x / Σ A over its
    # 60 × 25 and 25 × 35 bars, and its far vertex the end of an arm, (60, 0); the T's
    # centroid is 38 mm above its stem's foot and its far vertex a corner of that foot
    c = (60 * 25 * 30 + 25 * 35 * 12.5) / (60 * 25 + 25 * 35)
    assert builtin("T9").L == pytest.approx(math.hypot(60 - c, c) * MM, rel=1e-12)
    assert builtin("T10").L == pytest.approx(math.hypot(10, 38) * MM, rel=1e-12)


def test_ellipse_L_off_centre_by_sampling():
    s = Shape.union("e2", ellipses=[[0, 0, 30 * MM, 10 * MM, 0.4]],
                    circles=[[60 * MM, 0, 5 * MM]])
    t = np.linspace(0, 2 * np.pi, 200001)
    pts = _ellipse_param(s.ellipses[0], t)
    L_ell = np.max(np.linalg.norm(pts, axis=1))
    c = s.circles[0]
    assert s.L == pytest.approx(max(L_ell, math.hypot(*c[:2]) + c[2]), rel=1e-9)
    assert s.symmetry_order == 1


def test_symmetry_orders():
    expected = {"T1": 0, "T2": 0, "T3": 4, "T4": 2, "T5": 3, "T6": 6, "T7": 2, "T8": 2,
                "T9": 1, "T10": 1}
    assert {k: builtin(k).symmetry_order for k in BUILTIN_IDS} == expected
    # overlapping union (quadrature path) with 4-fold symmetry: a plus sign
    plus = Shape.union("plus", polygons=[[[-30 * MM, -5 * MM], [30 * MM, -5 * MM],
                                          [30 * MM, 5 * MM], [-30 * MM, 5 * MM]],
                                         [[-5 * MM, -30 * MM], [5 * MM, -30 * MM],
                                          [5 * MM, 30 * MM], [-5 * MM, 30 * MM]]])
    assert plus.symmetry_order == 4
    assert plus.area == pytest.approx((2 * 600 - 100) * MM**2, rel=1e-6)
    assert not plus._exact
    off = Shape.union("off", circles=[[0, 0, 0.01], [0.001, 0, 0.01]])
    assert off.symmetry_order == 2  # two equal discs: not concentric, 2-fold


def test_builtin_lookup():
    assert builtin("t3") is builtin("T3") is builtin("square-50")
    assert builtin("T10").name == "tee-60" == BUILTIN_NAMES["T10"]
    assert BUILTIN_IDS == tuple(f"T{i}" for i in range(1, 11))
    with pytest.raises(KeyError, match="T1 .*T10"):
        builtin("T11")


def test_array_layout():
    s = builtin("T3")
    for arr, cols in ((s.circles, 3), (s.ellipses, 5), (s.capsules, 5), (s.poly_vertices, 2)):
        assert arr.dtype == np.float64 and arr.flags.c_contiguous and arr.shape[1] == cols
    assert s.circles.shape == (0, 3) and s.poly_offsets.dtype == np.int64
    np.testing.assert_array_equal(s.poly_offsets, [0, 4])
    with pytest.raises(ValueError):
        s.poly_vertices[0, 0] = 1.0  # frozen


# -------------------------------------------------------------------------- moved()
@pytest.mark.parametrize("oid", ["T5", "T7", "T8", "T9", "bottle"])
def test_moved_consistency(oid):
    s = load_object_file(f"{CONFIGS}/bottle.yaml") if oid == "bottle" else builtin(oid)
    x, y, th = 0.031, 0.087, 2.3
    m = s.moved(x, y, th)
    R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    P = sample_points(s, 500, seed=13)
    W = P @ R.T + [x, y]
    np.testing.assert_allclose(m.sdf(W), s.sdf(P), atol=1e-12)
    np.testing.assert_allclose(m.sdf_grad(W), s.sdf_grad(P) @ R.T, atol=1e-9)
    P0, P1 = sample_segments(s, 300, seed=17)
    np.testing.assert_allclose(m.segment_distance(P0 @ R.T + [x, y], P1 @ R.T + [x, y]),
                               s.segment_distance(P0, P1), atol=1e-12)
    assert m.centroid == (x, y)
    assert (m.area, m.L, m.symmetry_order) == (s.area, s.L, s.symmetry_order)
    # moving a moved shape composes poses about the centroid
    m2 = m.moved(0.0, 0.0, -th)
    np.testing.assert_allclose(m2.sdf(P), s.sdf(P), atol=1e-12)


# ------------------------------------------------------------------- dict round trip
@pytest.mark.parametrize("oid", ["T6", "T7", "T8", "pear"])
def test_dict_round_trip(oid):
    s = load_object_file(f"{CONFIGS}/pear.yaml") if oid == "pear" else builtin(oid)
    for shape in (s, s.moved(0.01, 0.02, 0.5)):
        d = json.loads(json.dumps(shape.to_dict()))
        back = shape_from_dict(d)
        geometry = ("id", "name", "circles", "ellipses", "capsules", "polygons", "centroid")
        assert {k: back.to_dict()[k] for k in geometry} == {k: d[k] for k in geometry}
        np.testing.assert_array_equal(back.poly_vertices, shape.poly_vertices)
        np.testing.assert_array_equal(back.circles, shape.circles)
        assert back.centroid == shape.centroid
        assert back.symmetry_order == shape.symmetry_order
        assert (back.area, back.L) == (shape.area, shape.L)
        assert back.to_dict() == shape.to_dict()


def test_shape_from_dict_rejects_wrong_centroid():
    d = builtin("T3").to_dict()
    d["centroid"] = [0.01, 0.0]
    with pytest.raises(ValueError, match="centroid"):
        shape_from_dict(d)
    d = builtin("T3").to_dict()
    d["area"] *= 1.01
    with pytest.raises(ValueError, match="area"):
        shape_from_dict(d)


def test_boundary_polylines_lie_on_boundary():
    for oid in BUILTIN_IDS:
        s = builtin(oid)
        for line in s.boundary():
            assert line.ndim == 2 and line.shape[1] == 2
            np.testing.assert_array_equal(line[0], line[-1])
            assert np.max(np.abs(s.sdf(line))) < 1e-12


def test_direct_construction_validation():
    sq = [[0, 0], [0.01, 0], [0.01, 0.01], [0, 0.01]]
    cases = [
        (dict(polygons=[sq[::-1]]), "clockwise; list them counter-clockwise"),
        (dict(polygons=[[[0, 0], [0.01, 0.01], [0.01, 0], [0, 0.01]]]), "self-intersecting"),
        (dict(polygons=[[[0, 0], [0.02, 0], [0.01, 0], [0.01, 0.01]]]), "self-intersecting"),
        (dict(polygons=[sq + [[0, 0]]]), "repeated"),
        (dict(polygons=[sq[:2]]), "at least 3"),
        (dict(circles=[[0, 0, -1.0]]), "positive"),
        (dict(circles=[[0, 0, 11.0]]), "10 m"),
        (dict(ellipses=[[0, 0, 0.01, np.nan, 0]]), "finite"),
        (dict(capsules=[[0, 0, 1, 0, 0]]), "positive"),
        (dict(), "at least one primitive"),
    ]
    for kwargs, what in cases:
        with pytest.raises(ValueError, match=re.escape(what)):
            Shape.union("bad", **kwargs)


def _eberly_bisection(y0, y1, e0, e1):
    """Eberly's plain bisection to adjacent floats (slow, scalar): a precision reference."""
    z0, z1 = y0 / e0, y1 / e1
    g = z0 * z0 + z1 * z1 - 1
    r0 = (e0 / e1) ** 2
    n0 = r0 * z0
    s0, s1 = z1 - 1, (0.0 if g < 0 else math.hypot(n0, z1) - 1)
    for _ in range(2200):
        sm = 0.5 * (s0 + s1)
        if sm in (s0, s1):
            break
        gg = (n0 / (sm + r0)) ** 2 + (z1 / (sm + 1)) ** 2 - 1
        if gg == 0:
            break
        s0, s1 = (sm, s1) if gg > 0 else (s0, sm)
    return math.hypot(r0 * y0 / (sm + r0) - y0, y1 / (sm + 1) - y1)


def test_ellipse_distance_machine_precision():
    s = builtin("T7")
    P = np.abs(rng(21).uniform(-0.05, 0.05, size=(3000, 2))) + 1e-9
    got = np.abs(s.sdf(P))
    ref = np.array([_eberly_bisection(x, y, 0.035, 0.020) for x, y in P])
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-14)
