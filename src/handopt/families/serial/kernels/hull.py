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

from handopt.jit import kernel, nrt_free

EPS = 2.220446049250313e-16


# One explicit signature each: their index arguments are often loop variables that start
# at a literal 0, and numba would otherwise compile them again for Literal[int](0).
@nrt_free("boolean(float64[:, ::1], int64, int64, float64[::1], float64[::1], float64[::1], float64[::1])")
def _edge(X, v, w, ux, uy, ed, ee):
    """Outward unit normal, offset and offset error bound of the CCW edge v → w (D = 2):
    the normal of a rounded edge is accurate to ~4ε, times |midpoint|, plus rounding."""
    dx = X[w, 0] - X[v, 0]
    dy = X[w, 1] - X[v, 1]
    ln = np.sqrt(dx * dx + dy * dy)
    if not ln > 0.0:
        return False
    ux[v] = dy / ln
    uy[v] = -dx / ln
    ed[v] = 0.5 * ((ux[v] * X[v, 0] + uy[v] * X[v, 1]) + (ux[v] * X[w, 0] + uy[v] * X[w, 1]))
    ee[v] = 8.0 * EPS * (abs(X[v, 0] + X[w, 0]) + abs(X[v, 1] + X[w, 1]))
    return True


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
        if not _edge(X, v, w, ux, uy, ed, ee):
            return False, 0.0, 0.0, 0.0
    nv = 3
    start = i0
    for _ in range(m + 1):
        v0 = start  # nearest edge
        r = ed[start]
        v = nxt[start]
        for _k in range(nv - 1):
            if ed[v] < r:
                r, v0 = ed[v], v
            v = nxt[v]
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
        a = v0  # the chain of edges visible from eye: from vertex a to vertex b
        gone = 0
        while ux[prv[a]] * X[eye, 0] + uy[prv[a]] * X[eye, 1] - ed[prv[a]] > tol and gone < nv:
            a = prv[a]
            gone += 1
        b = nxt[v0]
        while ux[b] * X[eye, 0] + uy[b] * X[eye, 1] - ed[b] > tol and gone < nv:
            b = nxt[b]
            gone += 1
        if a == b or gone >= nv - 1:
            return False, 0.0, 0.0, 0.0
        nxt[a] = eye
        prv[eye] = a
        nxt[eye] = b
        prv[b] = eye
        isv[eye] = True
        nv -= gone - 1
        start = a
        if not (_edge(X, a, eye, ux, uy, ed, ee) and _edge(X, eye, b, ux, uy, ed, ee)):
            return False, 0.0, 0.0, 0.0
    else:
        return False, 0.0, 0.0, 0.0
    lo = np.inf
    v = start
    for _k in range(nv):
        lo = min(lo, ed[v] - ee[v])
        v = nxt[v]
    if v != start:
        return False, 0.0, 0.0, 0.0
    return True, r, lo, hi


@nrt_free("boolean(float64[:, ::1], int64, int64, int64, float64[:, ::1], float64[::1], float64[::1], int64)")
def _plane(X, a, b, c, fn, fd, fe, f):
    """Unit outward normal fn[f] and offset fd[f] of triangle (a, b, c) (CCW seen from
    outside), from its two shortest edges (the best-conditioned cross product), and
    fe[f] = 1/sin² of their angle, the conditioning of the normal (see _offset_error).
    False if degenerate."""
    lab = lbc = lca = 0.0
    for q in range(3):
        lab += (X[b, q] - X[a, q]) ** 2
        lbc += (X[c, q] - X[b, q]) ** 2
        lca += (X[a, q] - X[c, q]) ** 2
    if lbc >= lab and lbc >= lca:
        o, p, r, uu, vv = a, b, c, lab, lca
    elif lca >= lab:
        o, p, r, uu, vv = b, c, a, lbc, lab
    else:
        o, p, r, uu, vv = c, a, b, lca, lbc
    ux, uy, uz = X[p, 0] - X[o, 0], X[p, 1] - X[o, 1], X[p, 2] - X[o, 2]
    vx, vy, vz = X[r, 0] - X[o, 0], X[r, 1] - X[o, 1], X[r, 2] - X[o, 2]
    nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    ln = np.sqrt(nx * nx + ny * ny + nz * nz)
    if not ln > 0.0:
        return False
    fn[f, 0], fn[f, 1], fn[f, 2] = nx / ln, ny / ln, nz / ln
    s = 0.0
    for q in range(3):
        s += fn[f, q] * (X[a, q] + X[b, q] + X[c, q])
    fd[f] = s / 3.0
    fe[f] = uu * vv / (ln * ln)
    return True


@nrt_free
def _offset_error(X, fv, fe, f):
    """Bound on |fd[f] − offset of the exact plane through facet f's three points|: the
    normal's direction error ≤ ~6ε/sin (cross product of rounded edges, normalisation),
    times |centroid|, plus the rounding of the offset itself."""
    c2 = 0.0
    for q in range(3):
        c2 += (X[fv[f, 0], q] + X[fv[f, 1], q] + X[fv[f, 2], q]) ** 2
    return EPS * (8.0 * np.sqrt(fe[f]) + 16.0) * np.sqrt(c2) / 3.0


@kernel(inline="always")
def _dist(X, fn, fd, f, i):
    return fn[f, 0] * X[i, 0] + fn[f, 1] * X[i, 1] + fn[f, 2] * X[i, 2] - fd[f]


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
    vis, hf, he, sf, se, sc, free, newf = stk[0], stk[1], stk[2], stk[3], stk[4], stk[5], stk[6], stk[7]
    FM = fv.shape[0]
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
    if not _plane(X, i0, i1, i2, fn, fd, fe, 0):
        return False, 0.0, 0.0, 0.0
    i3 = 0
    best = -1.0
    for i in range(m):
        d = abs(_dist(X, fn, fd, 0, i))
        if d > best:
            best, i3 = d, i
    if best <= 100.0 * tol:
        return False, 0.0, 0.0, 0.0
    if _dist(X, fn, fd, 0, i3) > 0.0:
        i1, i2 = i2, i1  # put i3 below the base (i0, i1, i2)
    tet = ((i0, i1, i2), (i0, i3, i1), (i1, i3, i2), (i2, i3, i0))
    tnb = ((1, 2, 3), (3, 2, 0), (1, 3, 0), (2, 1, 0))
    for f in range(4):
        for q in range(3):
            fv[f, q] = tet[f][q]
            nb[f, q] = tnb[f][q]
        if not _plane(X, fv[f, 0], fv[f, 1], fv[f, 2], fn, fd, fe, f):
            return False, 0.0, 0.0, 0.0
        alive[f] = True
        mark[f] = 0
    vstamp[:m] = 0
    isv[:m] = False
    for v in (i0, i1, i2, i3):
        isv[v] = True
    top = 4  # slots in use: [0, top); dead ones are recycled via the stack `free`
    nfree = 0
    for rnd in range(1, m + 2):
        f0 = -1  # nearest facet of K
        r = np.inf
        for f in range(top):
            if alive[f] and fd[f] < r:
                r, f0 = fd[f], f
        eye = 0  # support point of X in its normal direction
        hi = -np.inf
        for i in range(m):
            v = fn[f0, 0] * X[i, 0] + fn[f0, 1] * X[i, 1] + fn[f0, 2] * X[i, 2]
            if v > hi:
                hi, eye = v, i
        if hi - fd[f0] <= tol:
            break  # f0 supports X
        # depth-first search of the facets visible from eye; horizon edges come out in order
        nvis = nh = 0
        mark[f0] = rnd
        vis[nvis] = f0
        nvis += 1
        sf[0], se[0], sc[0] = f0, 0, 0
        depth = 1
        while depth > 0:
            g = sf[depth - 1]
            if sc[depth - 1] == 3:
                depth -= 1
                continue
            e = (se[depth - 1] + sc[depth - 1]) % 3
            sc[depth - 1] += 1
            h = nb[g, e]
            if mark[h] == rnd:
                continue
            if _dist(X, fn, fd, h, eye) > tol:
                mark[h] = rnd
                vis[nvis] = h
                nvis += 1
                b = fv[g, (e + 1) % 3]
                tw = 0 if fv[h, 0] == b else (1 if fv[h, 1] == b else 2)  # edge b→a in h
                sf[depth], se[depth], sc[depth] = h, (tw + 1) % 3, 0
                depth += 1
            else:
                hf[nh], he[nh] = g, e
                nh += 1
        # the horizon must be one simple cycle (else the visible set was not a disc)
        if nh < 3 or isv[eye]:  # a vertex of K above a facet of K: K is not convex
            return False, 0.0, 0.0, 0.0
        for k in range(nh):
            a = fv[hf[k], he[k]]
            if vstamp[a] == rnd or fv[hf[k], (he[k] + 1) % 3] != fv[hf[(k + 1) % nh], he[(k + 1) % nh]]:
                return False, 0.0, 0.0, 0.0
            vstamp[a] = rnd
        for k in range(nh):  # a new facet (a, b, eye) on every horizon edge a→b
            g = hf[k]
            a, b = fv[g, he[k]], fv[g, (he[k] + 1) % 3]
            h = nb[g, he[k]]
            if nfree > 0:  # slots freed in earlier steps only: this step's are still read
                nfree -= 1
                s = free[nfree]
            elif top < FM:
                s = top
                mark[s] = 0
                top += 1
            else:
                return False, 0.0, 0.0, 0.0
            newf[k] = s
            fv[s, 0], fv[s, 1], fv[s, 2] = a, b, eye
            nb[s, 0] = h
            tw = 0 if fv[h, 0] == b else (1 if fv[h, 1] == b else 2)
            if fv[h, (tw + 1) % 3] != a:
                return False, 0.0, 0.0, 0.0
            nb[h, tw] = s
            if not _plane(X, a, b, eye, fn, fd, fe, s):
                return False, 0.0, 0.0, 0.0
        isv[eye] = True
        for k in range(nvis):  # retire the visible facets (slots reused next step)
            alive[vis[k]] = False
            free[nfree] = vis[k]
            nfree += 1
        for k in range(nh):
            s = newf[k]
            nb[s, 1] = newf[(k + 1) % nh]
            nb[s, 2] = newf[(k - 1) % nh]
            alive[s] = True
    else:
        return False, 0.0, 0.0, 0.0
    lo = np.inf
    for f in range(top):
        if not alive[f]:
            continue
        for e in range(3):
            h = nb[f, e]
            b = fv[f, (e + 1) % 3]
            tw = 0 if fv[h, 0] == b else (1 if fv[h, 1] == b else 2)
            if not alive[h] or nb[h, tw] != f or fv[h, (tw + 1) % 3] != fv[f, e]:
                return False, 0.0, 0.0, 0.0
        lo = min(lo, fd[f] - _offset_error(X, fv, fe, f))
    return True, r, lo, hi
