"""Numba kernels for the Ferrari–Canny radius of small point sets (fast path of ball_radius).

``_radius2`` and ``_radius3`` (expanding polytopes) return the smallest distance from
the origin to a hull facet plane, with a self-check: on any inconsistency they report
failure and the caller falls back to :func:`handopt.families.serial.ball.ball_radius` (qhull), so
a wrong answer needs a hull that passes every check below yet is wrong.

Robustness: a point within ``tol`` of the current hull is treated as inside, so the hull
may be slightly wrong near coplanar points; the result is therefore *certified* instead.
Both kernels also return bounds lo ≤ r_true ≤ hi (to rounding, which fe/ee bound):

- hi = max_i n·x_i for the unit normal n of the nearest facet (any unit n gives
  r_true ≤ max_i n·x_i);
- lo = min over facets of (offset − its error bound), valid whenever lo > 0 for any
  closed, consistently oriented surface with vertices in W: with the origin strictly
  inside every facet plane, each facet adds +1 to the surface's winding number about
  the origin, so that is ≥ 1, every ray from the origin meets the surface at distance
  ≥ lo, and the union of the cones (origin, facet) ⊂ conv W contains the ball B(0, lo).

The caller accepts r only when hi − lo is tiny; no convexity of the computed hull is
assumed.
"""
from __future__ import annotations

import numpy as np

from handopt.families.serial.kernels.polytope import (
    EPS,
    add_vertex,
    closed_surface_lo,
    dist,
    edge,
    nearest_edge,
    nearest_facet,
    plane,
    ring_lo,
    start_tetrahedron,
    visible_chain,
)
from handopt.jit import kernel, nrt_free

__all__ = ["EPS", "hull_work"]

@kernel
def _radius2(X, m, tol):
    """Nearest edge line of conv(X[:m]) (D = 2), by an expanding polygon → (ok, r, lo, hi).

    The 2-D analogue of :func:`_radius3`: a CCW ring of vertices grows from a triangle by
    the support point of the nearest edge's normal until that edge supports X.
    """
    nxt = np.empty(m, np.int64)
    prv = np.empty(m, np.int64)
    isv = np.zeros(m, np.bool_)
    ux = np.empty(m)
    uy = np.empty(m)
    ed = np.empty(m)
    ee = np.empty(m)
    a0 = a1 = b0 = b1 = 0
    for i in range(1, m):
        if X[i, 0] < X[a0, 0]:
            a0 = i
        if X[i, 0] > X[a1, 0]:
            a1 = i
        if X[i, 1] < X[b0, 1]:
            b0 = i
        if X[i, 1] > X[b1, 1]:
            b1 = i
    if (X[a1, 0] - X[a0, 0]) >= (X[b1, 1] - X[b0, 1]):
        i0, i1 = a0, a1
    else:
        i0, i1 = b0, b1
    dx, dy = X[i1, 0] - X[i0, 0], X[i1, 1] - X[i0, 1]
    i2 = 0
    best = 0.0
    for i in range(m):
        cr = dx * (X[i, 1] - X[i0, 1]) - dy * (X[i, 0] - X[i0, 0])
        if abs(cr) > abs(best):
            best, i2 = cr, i
    if not abs(best) > 100.0 * tol * np.sqrt(dx * dx + dy * dy):
        return False, 0.0, 0.0, 0.0
    if best < 0.0:
        i1, i2 = i2, i1  # counter-clockwise
    ring = (i0, i1, i2)
    for k in range(3):
        v, w = ring[k], ring[(k + 1) % 3]
        nxt[v] = w
        prv[w] = v
        isv[v] = True
        if not edge(X, v, w, ux, uy, ed, ee):
            return False, 0.0, 0.0, 0.0
    nv = 3
    start = i0
    for _ in range(m + 1):
        v0, r = nearest_edge(nxt, ed, start, nv)
        eye = 0  # support point of X in its normal direction
        hi = -np.inf
        for i in range(m):
            h = ux[v0] * X[i, 0] + uy[v0] * X[i, 1]
            if h > hi:
                hi, eye = h, i
        if hi - ed[v0] <= tol:
            break
        if isv[eye]:  # a vertex above an edge: the ring is not convex
            return False, 0.0, 0.0, 0.0
        a, b, gone = visible_chain(X, eye, v0, nxt, prv, ux, uy, ed, nv, tol)
        if a == b or gone >= nv - 1:
            return False, 0.0, 0.0, 0.0
        nxt[a] = eye
        prv[eye] = a
        nxt[eye] = b
        prv[b] = eye
        isv[eye] = True
        nv -= gone - 1
        start = a
        if not (edge(X, a, eye, ux, uy, ed, ee) and edge(X, eye, b, ux, uy, ed, ee)):
            return False, 0.0, 0.0, 0.0
    else:
        return False, 0.0, 0.0, 0.0
    ok, lo = ring_lo(nxt, ed, ee, start, nv)
    if not ok:
        return False, 0.0, 0.0, 0.0
    return True, r, lo, hi


@kernel
def hull_work(mmax):
    """Work arrays of :func:`_radius3` for up to ``mmax`` points (allocate once, reuse)."""
    FM = 8 * mmax + 64  # facet slots (dead ones are recycled); overflow = failure
    return (np.empty((FM, 3), np.int64), np.empty((FM, 3), np.int64), np.empty((FM, 3)),
            np.empty(FM), np.empty(FM), np.zeros(FM, np.bool_), np.empty(FM, np.int64),
            np.empty(mmax, np.int64), np.zeros(mmax, np.bool_), np.empty((8, FM), np.int64))


@nrt_free
def _radius3(X, m, tol, work):
    """Nearest facet plane of conv(X[:m]) (D = 3), by an expanding polytope.

    K = conv(S), S ⊂ X, grows from a tetrahedron: take K's facet f nearest the origin
    and the support point p = argmax n_f·x over all of X; if p is not above f (within
    ``tol``), f's plane supports X and r = offset(f); else add p to K (quickhull's
    horizon step) and repeat. Only the hull near the nearest facet is ever built.

    Returns (ok, r, lo, hi), the certificate of the module docstring; the surface of K is
    checked to be closed and consistently oriented at the end.
    """
    (fv, nb, fn, fd, fe, alive, mark, vstamp, isv, stk) = work
    # initial tetrahedron: widest pair of axis extremes, farthest from their line, from
    # their plane (the caller has rejected flat sets, so this is well conditioned)
    a0 = a1 = b0 = b1 = c0 = c1 = 0  # arg-min / arg-max of x, y, z (scalars: no loads)
    xa, xb, ya, yb, za, zb = X[0, 0], X[0, 0], X[0, 1], X[0, 1], X[0, 2], X[0, 2]
    for i in range(1, m):
        x, y, z = X[i, 0], X[i, 1], X[i, 2]
        if x < xa:
            xa, a0 = x, i
        if x > xb:
            xb, a1 = x, i
        if y < ya:
            ya, b0 = y, i
        if y > yb:
            yb, b1 = y, i
        if z < za:
            za, c0 = z, i
        if z > zb:
            zb, c1 = z, i
    ext = (a0, a1, b0, b1, c0, c1)
    i0 = i1 = 0
    best = -1.0
    for s in range(6):
        for t in range(s + 1, 6):
            d2 = 0.0
            for q in range(3):
                d2 += (X[ext[s], q] - X[ext[t], q]) ** 2
            if d2 > best:
                best, i0, i1 = d2, ext[s], ext[t]
    ux, uy, uz = X[i1, 0] - X[i0, 0], X[i1, 1] - X[i0, 1], X[i1, 2] - X[i0, 2]
    i2 = 0
    best = -1.0
    for i in range(m):
        vx, vy, vz = X[i, 0] - X[i0, 0], X[i, 1] - X[i0, 1], X[i, 2] - X[i0, 2]
        d2 = (uy * vz - uz * vy) ** 2 + (uz * vx - ux * vz) ** 2 + (ux * vy - uy * vx) ** 2
        if d2 > best:
            best, i2 = d2, i
    if not plane(X, i0, i1, i2, fn, fd, fe, 0):
        return False, 0.0, 0.0, 0.0
    i3 = 0
    best = -1.0
    for i in range(m):
        d = abs(dist(X, fn, fd, 0, i))
        if d > best:
            best, i3 = d, i
    if best <= 100.0 * tol:
        return False, 0.0, 0.0, 0.0
    if not start_tetrahedron(X, i0, i1, i2, i3, fv, nb, fn, fd, fe, alive, mark):
        return False, 0.0, 0.0, 0.0
    vstamp[:m] = 0
    isv[:m] = False
    for v in (i0, i1, i2, i3):
        isv[v] = True
    top = 4  # slots in use: [0, top); dead ones are recycled via the stack `free`
    nfree = 0
    for rnd in range(1, m + 2):
        f0, r = nearest_facet(alive, fd, top)
        eye = 0  # support point of X in its normal direction
        hi = -np.inf
        for i in range(m):
            v = fn[f0, 0] * X[i, 0] + fn[f0, 1] * X[i, 1] + fn[f0, 2] * X[i, 2]
            if v > hi:
                hi, eye = v, i
        if hi - fd[f0] <= tol:
            break  # f0 supports X
        if isv[eye]:  # a vertex of K above a facet of K: K is not convex
            return False, 0.0, 0.0, 0.0
        ok, nfree, top = add_vertex(X, fv, nb, fn, fd, fe, alive, mark, vstamp, stk, f0, eye, rnd, tol, nfree, top)
        if not ok:
            return False, 0.0, 0.0, 0.0
        isv[eye] = True
    else:
        return False, 0.0, 0.0, 0.0
    ok, lo = closed_surface_lo(X, fv, nb, fd, fe, alive, top)
    if not ok:
        return False, 0.0, 0.0, 0.0
    return True, r, lo, hi
