"""The Minkowski-sum radius (serial/minkowski.py, kernels/minkowski.py) against the
enumeration of every sum through ball_radius."""
import math

import numpy as np
import pytest

from handopt.families.serial.kernels.minkowski import minkowski_work, pose_minkowski_radius
from handopt.families.serial.minkowski import explicit_minkowski_radius, minkowski_radius

REL_TOL = 1e-7
CUBE = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
SQUARE = np.array([[x, y] for x in (-1, 1) for y in (-1, 1)], float)


def finger(rng, kind, D, m):
    """A finger's wrench set (m, D), most with the zero wrench."""
    if kind == "gauss":
        X = rng.normal(size=(m, D)) + rng.normal(scale=0.7, size=D)
    elif kind == "zeros":  # many exact zeros
        X = rng.normal(size=(m, D))
        X[rng.random(m) < 0.3] = 0.0
    elif kind == "lattice":  # exact ties and coplanar points
        X = rng.integers(-3, 4, size=(m, D)) * rng.choice([0.1, 0.37, 1 / 3])
    elif kind == "sphere":  # every point a vertex
        X = rng.normal(size=(m, D))
        X = X / np.linalg.norm(X, axis=1)[:, None] + rng.normal(scale=0.3, size=D)
    elif kind == "cone":  # a finger pushes within a cone: one-sided sets
        d = rng.normal(size=D)
        X = rng.random((m, 1)) * (d / np.linalg.norm(d) + 0.6 * rng.normal(size=(m, D)))
    else:  # "zero": a finger that cannot push
        return np.zeros((1, D))
    if rng.random() < 0.7:
        X[0] = 0.0
    return X


def random_case(rng, D):
    kinds = ["gauss", "zeros", "lattice", "sphere", "cone", "zero"]
    L = finger(rng, rng.choice(kinds), D, int(rng.integers(1, 61)))
    R = finger(rng, rng.choice(kinds), D, int(rng.integers(1, 61)))
    shape = rng.choice(["full"] * 5 + ["flat", "thin"])
    if shape != "full":  # both sets in one plane (a line for D = 2), one perhaps thickened
        n = rng.normal(size=D)
        n /= np.linalg.norm(n)
        L, R = L - np.outer(L @ n, n), R - np.outer(R @ n, n)
        if shape == "thin":
            L = L + rng.choice([1e-12, 1e-9, 1e-7, 3e-7, 1e-6, 1e-5]) * np.abs(L).max() * rng.normal(size=L.shape)
    if rng.random() < 0.2:  # the origin often outside
        R = R + rng.normal(scale=1.5, size=D)
    s = rng.choice([0.01, 0.1, 1.0, 10.0])  # N
    return L * s, R * s, shape


@pytest.mark.parametrize("D", [2, 3])
def test_equals_the_enumeration(D):
    rng = np.random.default_rng(D)
    seen = {"positive": 0, "zero": 0, "flat": 0}
    for _ in range(400):
        L, R, shape = random_case(rng, D)
        ref = explicit_minkowski_radius(L, R)
        assert abs(minkowski_radius(L, R) - ref) <= 1e-9
        seen["positive" if ref > 0 else "zero"] += 1
        seen["flat"] += shape == "flat"
    assert min(seen.values()) >= 30  # not vacuous: radii, zeros and flat sums all occur


def test_known_sets():
    zero3 = np.zeros((1, 3))
    assert minkowski_radius(CUBE, zero3) == pytest.approx(1.0, abs=1e-12)
    assert minkowski_radius(zero3, 0.5 * CUBE) == pytest.approx(0.5, abs=1e-12)
    # a segment ⊕ a square in the orthogonal plane is a box: its half-thickness
    seg = np.array([[0, 0, -0.3], [0, 0, 0.3], [0, 0, 0]])
    sq = np.array([[x, y, 0] for x in (-1.5, 1.5) for y in (-2, 2)], float)
    assert minkowski_radius(seg, sq) == pytest.approx(0.3, abs=1e-12)
    assert minkowski_radius(sq, seg) == pytest.approx(0.3, abs=1e-12)
    octa = np.vstack([np.eye(3), -np.eye(3)])
    assert minkowski_radius(CUBE, 0.1 * octa) == pytest.approx(1.1, abs=1e-12)
    assert minkowski_radius(octa, zero3) == pytest.approx(1 / math.sqrt(3), abs=1e-12)
    # origin outside, or on a facet
    assert minkowski_radius(CUBE, np.array([[3.0, 0, 0]])) == 0.0
    assert minkowski_radius(CUBE, np.array([[1.0, 0, 0], [2.0, 0, 0]])) == 0.0
    # flat ⊕ flat in one plane, and (D = 2) collinear ⊕ collinear
    flat = np.c_[CUBE[:, :2], np.zeros(8)]
    assert minkowski_radius(flat, 0.5 * flat) == 0.0
    assert minkowski_radius(np.array([[1.0, 1], [-1, -1]]), np.array([[2.0, 2], [0, 0]])) == 0.0
    # D = 2, NaN rows, empty sets and single points
    assert minkowski_radius(SQUARE, np.zeros((1, 2))) == pytest.approx(1.0, abs=1e-12)
    assert minkowski_radius(np.vstack([SQUARE, [np.nan, 0]]), 0.25 * SQUARE) == pytest.approx(1.25, abs=1e-12)
    assert minkowski_radius(np.full((3, 3), np.nan), CUBE) == 0.0
    assert minkowski_radius(np.empty((0, 2)), SQUARE) == 0.0
    assert minkowski_radius(np.ones((1, 3)), -np.ones((1, 3))) == 0.0
    with pytest.raises(ValueError):
        minkowski_radius(CUBE, SQUARE)


@pytest.mark.parametrize("D", [2, 3])
def test_at_the_threshold(D):
    """Inradius right at rel_tol·scale: the decision is the enumeration's, ties included."""
    box = np.array(np.meshgrid(*[[-1.0, 1.0]] * D, indexing="ij")).reshape(D, -1).T
    seen = set()
    for f in (1 - 1e-6, 1 - 1e-9, 1 - 1e-12, 1.0, 1 + 1e-12, 1 + 1e-9, 1 + 1e-6):
        for s in (0.5, 1.0, 13.0):
            delta = 2 * s * REL_TOL * f / (1 + REL_TOL * f)  # inradius = f·rel_tol·scale
            L = 0.7 * box * s
            L[:, 0] += 0.7 * s - delta
            R = np.vstack([np.zeros(D), 0.3 * box * s])
            R[:, 0] += 0.3 * s
            ref = explicit_minkowski_radius(L, R)
            assert minkowski_radius(L, R) == ref
            seen.add(ref > 0)
    assert seen == {True, False}


def test_the_kernel_decides_realistic_sets():
    """Opposed fingers' sets of 20–250 wrenches each: the kernel certifies ≥ 95 %."""
    rng = np.random.default_rng(11)
    w = minkowski_work(250, 250)
    certified = 0
    for k in range(200):
        D = 3 if k % 4 else 2
        mL, mR = rng.integers(20, 251, 2)
        d = rng.normal(size=D)
        d /= np.linalg.norm(d)
        L = rng.random((mL, 1)) * (d + 0.8 * rng.normal(size=(mL, D)))
        R = rng.random((mR, 1)) * (-d + 0.8 * rng.normal(size=(mR, D)))
        L[0] = R[0] = 0.0
        s = rng.choice([0.01, 1.0, 10.0])
        back, r = pose_minkowski_radius(L * s, mL, R * s, mR, D, REL_TOL, w)
        certified += not back
        if not back and k % 20 == 0:  # a few checks of the big sums themselves
            assert abs(r - explicit_minkowski_radius(L * s, R * s)) <= 1e-9
    assert certified >= 190
