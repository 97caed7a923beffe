"""Shapes and samples shared by the object and collision-kernel tests."""
from __future__ import annotations

import numpy as np
import shapely

from handopt.objects import Shape, builtin

MM = 1e-3
POLY_IDS = ["T3", "T4", "T5", "T6", "T9", "T10"]


def rng(seed=0):
    return np.random.default_rng(seed)


def sample_points(shape, n=2000, seed=0):
    """Points around and inside the shape, plus the centroid and the vertices."""
    r = rng(seed)
    P = r.uniform(-1.6 * shape.L, 1.6 * shape.L, size=(n, 2))
    P[: n // 4] *= 0.5  # more points inside
    return P


def sample_segments(shape, n=1500, seed=1):
    r = rng(seed)
    P0 = r.uniform(-1.8 * shape.L, 1.8 * shape.L, size=(n, 2))
    P1 = P0 + r.normal(scale=0.6 * shape.L, size=(n, 2))
    P1[:50] = P0[:50]  # degenerate (point) segments
    return P0, P1


def shapely_poly(shape):
    assert len(shape.polygons) == 1
    return shapely.Polygon(shape.polygons[0])


ELLIPSES = [
    ("T7", None),
    ("tilted", Shape.union("tilted", ellipses=[[3 * MM, -2 * MM, 12 * MM, 31 * MM, 0.7]])),
    ("flat", Shape.union("flat", ellipses=[[0, 0, 50 * MM, 2 * MM, -0.2]])),
]


def ellipse_shape(name, shape):
    """The shape of an ELLIPSES case (T7 is the built-in)."""
    return builtin("T7") if shape is None else shape
