"""Numba kernels shared by the expanding polytopes of hull.py and minkowski.py.

A polytope K is a closed, consistently oriented triangle surface in slot arrays: facet f
has vertices ``fv[f]`` (counter-clockwise seen from outside), neighbours ``nb[f, e]``
across its edge e = fv[f, e] → fv[f, (e + 1) % 3], unit outward normal ``fn[f]``, offset
``fd[f]`` and conditioning ``fe[f]`` (:func:`plane`), and a flag ``alive[f]``; dead slots
are recycled through the stack ``free``. ``X`` holds the vertices' coordinates (the
point set for hull.py, the materialised sums for minkowski.py), so each kernel only
differs in where the next vertex (the "eye") comes from. One growth step is
:func:`add_vertex` (:func:`visible_horizon`, :func:`horizon_is_cycle`, :func:`add_cone`,
:func:`retire_and_link`), quickhull's horizon step; every failure is reported (False), never
repaired, so the callers' certificates hold (hull.py's module docstring).

In 2-D the polytope is a counter-clockwise ring: vertex v's successor ``nxt[v]`` and
predecessor ``prv[v]``, the edge v → nxt[v] with normal (ux[v], uy[v]), offset ed[v] and
error bound ee[v] (:func:`edge`); :func:`visible_chain` and :func:`ring_lo` are its step
and its certificate.
"""
from __future__ import annotations

import numpy as np

from handopt.jit import kernel, nrt_free

EPS = 2.220446049250313e-16

# Explicit signatures: index arguments are often loop variables that start at a literal 0,
# and numba would otherwise compile each kernel again for Literal[int](0).
_F1, _F2, _I1, _I2, _B1 = "float64[::1]", "float64[:, ::1]", "int64[::1]", "int64[:, ::1]", "boolean[::1]"


@nrt_free("boolean(float64[:, ::1], int64, int64, float64[::1], float64[::1], float64[::1], float64[::1])")
def edge(X, v, w, ux, uy, ed, ee):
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


@nrt_free("boolean(float64[:, ::1], int64, int64, int64, float64[:, ::1], float64[::1], float64[::1], int64)")
def plane(X, a, b, c, fn, fd, fe, f):
    """Unit outward normal fn[f] and offset fd[f] of triangle (a, b, c) (CCW seen from
    outside), from its two shortest edges (the best-conditioned cross product), and
    fe[f] = 1/sin² of their angle, the conditioning of the normal (see offset_error).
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


@nrt_free("float64(float64[:, ::1], int64[:, ::1], float64[::1], int64)")
def offset_error(X, fv, fe, f):
    """Bound on |fd[f] − offset of the exact plane through facet f's three points|: the
    normal's direction error ≤ ~6ε/sin (cross product of rounded edges, normalisation),
    times |centroid|, plus the rounding of the offset itself. (Typed, as its callers
    are: a kernel compiled on import must not leave a lazily compiled callee's cache
    entry, which would make a fresh install's cache look warm.)"""
    c2 = 0.0
    for q in range(3):
        c2 += (X[fv[f, 0], q] + X[fv[f, 1], q] + X[fv[f, 2], q]) ** 2
    return EPS * (8.0 * np.sqrt(fe[f]) + 16.0) * np.sqrt(c2) / 3.0


@kernel(inline="always")
def dist(X, fn, fd, f, i):
    """Signed distance of X[i] above facet f's plane."""
    return fn[f, 0] * X[i, 0] + fn[f, 1] * X[i, 1] + fn[f, 2] * X[i, 2] - fd[f]


@nrt_free(f"boolean({_F2}, int64, int64, int64, int64, {_I2}, {_I2}, {_F2}, {_F1}, {_F1}, {_B1}, {_I1})")
def start_tetrahedron(X, i0, i1, i2, i3, fv, nb, fn, fd, fe, alive, mark):
    """Facets 0..3 of the tetrahedron on X[i0], X[i1], X[i2] (the base, whose plane is
    facet 0's already) and X[i3] off it, oriented outward → ok."""
    if dist(X, fn, fd, 0, i3) > 0.0:
        i1, i2 = i2, i1  # put i3 below the base (i0, i1, i2)
    tet = ((i0, i1, i2), (i0, i3, i1), (i1, i3, i2), (i2, i3, i0))
    tnb = ((1, 2, 3), (3, 2, 0), (1, 3, 0), (2, 1, 0))
    for f in range(4):
        for q in range(3):
            fv[f, q] = tet[f][q]
            nb[f, q] = tnb[f][q]
        if not plane(X, fv[f, 0], fv[f, 1], fv[f, 2], fn, fd, fe, f):
            return False
        alive[f] = True
        mark[f] = 0
    return True


@nrt_free(f"Tuple((int64, float64))({_B1}, {_F1}, int64)")
def nearest_facet(alive, fd, top):
    """The live facet of least offset (nearest the origin's side) → (f0, its offset)."""
    f0 = -1
    r = np.inf
    for f in range(top):
        if alive[f] and fd[f] < r:
            r, f0 = fd[f], f
    return f0, r


@nrt_free(f"UniTuple(int64, 2)({_F2}, {_I2}, {_I2}, {_F2}, {_F1}, "
          f"{_I1}, {_I2}, int64, int64, int64, float64)")
def visible_horizon(X, fv, nb, fn, fd, mark, stk, f0, eye, rnd, tol):
    """Depth-first search of the facets visible from X[eye] (more than ``tol`` above their
    plane), from the visible facet f0 → (nvis, nh): the visible facets in stk[0][:nvis]
    (marked ``rnd``), and the horizon edges, in order round the horizon, as facet
    stk[1][k] and edge stk[2][k] (k < nh) of the facets that stay."""
    vis, hf, he, sf, se, sc = stk[0], stk[1], stk[2], stk[3], stk[4], stk[5]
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
        if dist(X, fn, fd, h, eye) > tol:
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
    return nvis, nh


@nrt_free("boolean(int64[:, ::1], int64[:, ::1], int64, int64[::1], int64)")
def horizon_is_cycle(fv, stk, nh, vstamp, rnd):
    """Whether the horizon of :func:`visible_horizon` is one simple cycle (else the
    visible set was not a disc); stamps its vertices ``rnd`` in ``vstamp``."""
    hf, he = stk[1], stk[2]
    if nh < 3:
        return False
    for k in range(nh):
        a = fv[hf[k], he[k]]
        if vstamp[a] == rnd or fv[hf[k], (he[k] + 1) % 3] != fv[hf[(k + 1) % nh], he[(k + 1) % nh]]:
            return False
        vstamp[a] = rnd
    return True


@nrt_free(f"Tuple((boolean, int64, int64))({_F2}, {_I2}, {_I2}, {_F2}, {_F1}, {_F1}, "
          f"{_I1}, {_I2}, int64, int64, int64, int64)")
def add_cone(X, fv, nb, fn, fd, fe, mark, stk, nh, eye, nfree, top):
    """A new facet (a, b, eye) on every horizon edge a → b, in slots freed by earlier
    steps or new ones (listed in stk[7][:nh]) → (ok, nfree, top). Their links across the
    horizon are set; their links to each other are :func:`retire_and_link`'s."""
    hf, he, free, newf = stk[1], stk[2], stk[6], stk[7]
    FM = fv.shape[0]
    for k in range(nh):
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
            return False, nfree, top
        newf[k] = s
        fv[s, 0], fv[s, 1], fv[s, 2] = a, b, eye
        nb[s, 0] = h
        tw = 0 if fv[h, 0] == b else (1 if fv[h, 1] == b else 2)
        if fv[h, (tw + 1) % 3] != a:
            return False, nfree, top
        nb[h, tw] = s
        if not plane(X, a, b, eye, fn, fd, fe, s):
            return False, nfree, top
    return True, nfree, top


@nrt_free("int64(int64[:, ::1], boolean[::1], int64[:, ::1], int64, int64, int64)")
def retire_and_link(nb, alive, stk, nvis, nh, nfree):
    """Retire the visible facets (their slots reusable from the next step) and close the
    ring of new facets round the eye → nfree."""
    vis, free, newf = stk[0], stk[6], stk[7]
    for k in range(nvis):
        alive[vis[k]] = False
        free[nfree] = vis[k]
        nfree += 1
    for k in range(nh):
        s = newf[k]
        nb[s, 1] = newf[(k + 1) % nh]
        nb[s, 2] = newf[(k - 1) % nh]
        alive[s] = True
    return nfree


@nrt_free(f"Tuple((boolean, int64, int64))({_F2}, {_I2}, {_I2}, {_F2}, {_F1}, {_F1}, {_B1}, {_I1}, "
          f"{_I1}, {_I2}, int64, int64, int64, float64, int64, int64)")
def add_vertex(X, fv, nb, fn, fd, fe, alive, mark, vstamp, stk, f0, eye, rnd, tol, nfree, top):
    """Add X[eye], above facet f0, to the polytope: the facets it sees give way to a cone
    of new facets on their horizon (step ``rnd`` of the caller's growth) → (ok, nfree,
    top); False when the visible set is not a disc or the slots run out."""
    nvis, nh = visible_horizon(X, fv, nb, fn, fd, mark, stk, f0, eye, rnd, tol)
    if not horizon_is_cycle(fv, stk, nh, vstamp, rnd):
        return False, nfree, top
    ok, nfree, top = add_cone(X, fv, nb, fn, fd, fe, mark, stk, nh, eye, nfree, top)
    if not ok:
        return False, nfree, top
    return True, retire_and_link(nb, alive, stk, nvis, nh, nfree), top


@nrt_free(f"Tuple((boolean, float64))({_F2}, {_I2}, {_I2}, {_F1}, {_F1}, {_B1}, int64)")
def closed_surface_lo(X, fv, nb, fd, fe, alive, top):
    """Whether the live facets form a closed, consistently oriented surface, and then the
    least offset minus its error bound over them (the certificate's lo) → (ok, lo)."""
    lo = np.inf
    for f in range(top):
        if not alive[f]:
            continue
        for e in range(3):
            h = nb[f, e]
            b = fv[f, (e + 1) % 3]
            tw = 0 if fv[h, 0] == b else (1 if fv[h, 1] == b else 2)
            if not alive[h] or nb[h, tw] != f or fv[h, (tw + 1) % 3] != fv[f, e]:
                return False, 0.0
        lo = min(lo, fd[f] - offset_error(X, fv, fe, f))
    return True, lo


@nrt_free(f"Tuple((int64, float64))({_I1}, {_F1}, int64, int64)")
def nearest_edge(nxt, ed, start, nv):
    """The ring edge of least offset, going round from ``start`` → (v0, its offset)."""
    v0 = start
    r = ed[start]
    v = nxt[start]
    for _k in range(nv - 1):
        if ed[v] < r:
            r, v0 = ed[v], v
        v = nxt[v]
    return v0, r


@nrt_free(f"UniTuple(int64, 3)({_F2}, int64, int64, {_I1}, {_I1}, {_F1}, {_F1}, {_F1}, int64, float64)")
def visible_chain(X, eye, v0, nxt, prv, ux, uy, ed, nv, tol):
    """The chain of ring edges visible from X[eye] round the visible edge v0 → (a, b, gone):
    it runs from vertex a to vertex b, and ``gone`` vertices lie strictly inside it. The
    caller rejects a == b or gone ≥ nv − 1 (the whole ring visible)."""
    a = v0
    gone = 0
    while ux[prv[a]] * X[eye, 0] + uy[prv[a]] * X[eye, 1] - ed[prv[a]] > tol and gone < nv:
        a = prv[a]
        gone += 1
    b = nxt[v0]
    while ux[b] * X[eye, 0] + uy[b] * X[eye, 1] - ed[b] > tol and gone < nv:
        b = nxt[b]
        gone += 1
    return a, b, gone


@nrt_free(f"Tuple((boolean, float64))({_I1}, {_F1}, {_F1}, int64, int64)")
def ring_lo(nxt, ed, ee, start, nv):
    """Whether the ring from ``start`` closes after nv edges, and then the least edge offset
    minus its error bound (the certificate's lo) → (ok, lo)."""
    lo = np.inf
    v = start
    for _k in range(nv):
        lo = min(lo, ed[v] - ee[v])
        v = nxt[v]
    return v == start, lo
