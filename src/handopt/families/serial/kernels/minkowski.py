"""Numba kernels for the Ferrari–Canny radius of a Minkowski sum W = W_L ⊕ W_R.

W = {a + b : a ∈ W_L, b ∈ W_R} is never enumerated: h_W(u) = h_L(u) + h_R(u), and a
support point of W is argmax_L + argmax_R, a query in O(|W_L| + |W_R|).
:func:`minkowski_radius3` and :func:`minkowski_radius2` are hull.py's expanding polytopes
(``_radius3``, ``_radius2``) with each scan "support point of X in direction n" replaced
by that query; their vertices are materialised sums fl(a + b), the enumeration's own rows,
so hull.py's certificate holds as it is: lo ≤ r_true ≤ hi, r_true the signed distance from
the origin to the nearest facet plane of conv W (to rounding). Differences, conservative:
the initial simplex comes from support queries (± axes; their widest pair; the farthest
from its line of ± two perpendicular directions; the farther of ± the normal of those
three); every unit query direction u bounds r_true ≤ h_W(u), so hi is the least bound met
and stays valid when ok is False (inf if none), which proves a flat set (whose simplex
fails) thin; "the eye is already a vertex" is told by its pair of finger rows.

**Rule of** :func:`pose_minkowski_radius`: r = 0 when fewer than D + 1 sums exist, when
the origin is not strictly inside the sum's bounding box (the sum of the fingers' boxes:
exactly the enumeration's, rounding being monotone), or when hi < rel_tol·scale − margin,
i.e. the sum is flat or thinner than the certification resolves. r is accepted when
lo > rel_tol·scale + margin and hi − lo ≤ ``ACCURACY``; otherwise (a failed self-check, a
threshold too close to call, a loose certificate) the caller uses the explicit path.
ball_radius's σ_min flatness rule is not evaluated: the enumeration's σ_min ≥ √2·r_true
(every unit u has points at ≥ r_true and ≤ −r_true along it), so acceptance also asks
2·lo² to clear that rule's threshold by numpy's eigenvalue rounding band.
"""
from __future__ import annotations

import numpy as np

from handopt.families.serial.kernels.polytope import (
    EPS,
    add_vertex,
    closed_surface_lo,
    edge,
    nearest_edge,
    nearest_facet,
    plane,
    ring_lo,
    start_tetrahedron,
    visible_chain,
)
from handopt.jit import kernel, nrt_free

# the values of handopt.families.serial.kernels.scoring (which imports this module)
HULL_TOL = 32.0 * EPS  # × scale: "inside the hull" tolerance of the kernels
ACCURACY = 5e-13  # N: certified radii must be this tight, else the explicit path


_F1, _F2, _I1, _I2 = "float64[::1]", "float64[:, ::1]", "int64[::1]", "int64[:, ::1]"
_WORK = (_F2, _F2, _I2, _I2, _I1, _I2, _I2, _F2, _F1, _F1, "boolean[::1]", _I1, _I1, _I2,
         _I1, _I1, _F1, _F1, _F1, _F1)


# a signature: callers pass sizes that numba may type as literals (a copy for each)
@kernel(f"Tuple(({', '.join(_WORK)}))(int64, int64)")
def minkowski_work(mL_max, mR_max):
    """Work arrays of the kernels below for finger sets of up to ``mL_max`` and ``mR_max``
    points: an opaque tuple of 20 arrays (vertex buffers and their finger rows, the
    (mL_max, mR_max) vertex-stamp table and its counter, facet and ring arrays; about
    8·mL_max·mR_max + 3000·(mL_max + mR_max) bytes). Allocate once and reuse, one call at a
    time (one per thread). A vertex or facet overflow is a failure (fallback), never a
    wrong answer."""
    VM = 4 * (mL_max + mR_max) + 64  # vertex slots: the 12 of the initial queries + rounds
    FM = 4 * VM + 64  # facet slots (dead ones are recycled)
    return (np.empty((VM, 3)), np.empty((VM, 2)), np.empty((VM, 2), np.int64),
            np.zeros((max(mL_max, 1), max(mR_max, 1)), np.int64), np.zeros(1, np.int64),
            np.empty((FM, 3), np.int64), np.empty((FM, 3), np.int64), np.empty((FM, 3)),
            np.empty(FM), np.empty(FM), np.zeros(FM, np.bool_), np.empty(FM, np.int64),
            np.empty(VM, np.int64), np.empty((8, FM), np.int64),
            np.empty(VM, np.int64), np.empty(VM, np.int64), np.empty(VM), np.empty(VM),
            np.empty(VM), np.empty(VM))


# Explicit signatures: slot arguments are often literals, which would compile a copy each.
@nrt_free("int64(float64[:, ::1], int64, float64, float64, float64, int64)")
def _argmax(X, m, nx, ny, nz, c):
    """First index of max n·x over X[:m]; c = 2 (D = 3), or c = 1 with nz = 0 (D = 2:
    the exact 0·y added changes no comparison)."""
    k = 0
    best = -np.inf
    for i in range(m):
        h = nx * X[i, 0] + ny * X[i, 1] + nz * X[i, c]
        if h > best:
            best, k = h, i
    return k


@nrt_free("float64(float64[:, ::1], int64, float64[:, ::1], int64, float64, float64, float64, "
          "float64[:, ::1], int64[:, ::1], int64)")
def _query(XL, mL, XR, mR, nx, ny, nz, V, VP, k):
    """Materialise the sum's support point in direction n into V[k] (its finger rows into
    VP[k]; nz = 0 when D = 2); returns n·V[k], the enumeration's support value (to
    rounding)."""
    D = V.shape[1]
    i = _argmax(XL, mL, nx, ny, nz, D - 1)
    j = _argmax(XR, mR, nx, ny, nz, D - 1)
    VP[k, 0], VP[k, 1] = i, j
    for q in range(D):
        V[k, q] = XL[i, q] + XR[j, q]
    return nx * V[k, 0] + ny * V[k, 1] + nz * V[k, D - 1]


@nrt_free
def minkowski_radius3(XL, mL, XR, mR, tol, work):
    """Nearest facet plane of conv(XL[:mL] ⊕ XR[:mR]) (D = 3) → (ok, r, lo, hi) (N).

    XL, XR: (≥ mL, 3), (≥ mR, 3) float64, C-contiguous, finite (N); tol: "inside the hull"
    tolerance (N), ``HULL_TOL`` × the sum's largest coordinate; work: :func:`minkowski_work`
    with capacities ≥ (mL, mR). Results as hull.py's ``_radius3`` (r the nearest facet's
    offset), except that hi is the least support bound met, valid even when ok is False.
    """
    V, VP, seen, cnt = work[0], work[2], work[3], work[4]
    fv, nb, fn, fd, fe, alive, mark, vstamp, stk = (work[5], work[6], work[7], work[8], work[9], work[10],
                                                    work[11], work[12], work[13])
    VM = V.shape[0]
    if mL < 1 or mR < 1 or mL > seen.shape[0] or mR > seen.shape[1]:
        return False, 0.0, 0.0, np.inf
    cnt[0] += 1  # this call's stamp in `seen`: no clearing between calls
    stamp = cnt[0]
    hmin = np.inf
    for s in range(6):  # slots 0..5: −x, +x, −y, +y, −z, +z
        sg = 1.0 if s % 2 == 1 else -1.0
        hmin = min(hmin, _query(XL, mL, XR, mR, sg * (s < 2), sg * (1 < s < 4), sg * (s > 3), V, VP, s))
    i0 = i1 = 0
    best = -1.0
    for s in range(6):  # widest pair of extremes
        for t in range(s + 1, 6):
            d2 = (V[s, 0] - V[t, 0]) ** 2 + (V[s, 1] - V[t, 1]) ** 2 + (V[s, 2] - V[t, 2]) ** 2
            if d2 > best:
                best, i0, i1 = d2, s, t
    ux, uy, uz = V[i1, 0] - V[i0, 0], V[i1, 1] - V[i0, 1], V[i1, 2] - V[i0, 2]
    lu = np.sqrt(ux * ux + uy * uy + uz * uz)
    if not lu > 100.0 * tol:
        return False, 0.0, 0.0, hmin  # a point, to the tolerance
    ux, uy, uz = ux / lu, uy / lu, uz / lu
    # two unit directions ⟂ u: a = u × (the axis u is least along), b = u × a
    k = 0 if abs(ux) <= min(abs(uy), abs(uz)) else (1 if abs(uy) <= abs(uz) else 2)
    ax, ay, az = (0.0, uz, -uy) if k == 0 else ((-uz, 0.0, ux) if k == 1 else (uy, -ux, 0.0))
    la = np.sqrt(ax * ax + ay * ay + az * az)
    ax, ay, az = ax / la, ay / la, az / la
    bx, by, bz = uy * az - uz * ay, uz * ax - ux * az, ux * ay - uy * ax
    i2 = 6
    best = -1.0
    for s in range(6, 10):  # slots 6..9: ±a, ±b; keep the farthest from the line
        sg = 1.0 if s % 2 == 1 else -1.0
        cx, cy, cz = (ax, ay, az) if s < 8 else (bx, by, bz)
        hmin = min(hmin, _query(XL, mL, XR, mR, sg * cx, sg * cy, sg * cz, V, VP, s))
        da = ax * (V[s, 0] - V[i0, 0]) + ay * (V[s, 1] - V[i0, 1]) + az * (V[s, 2] - V[i0, 2])
        db = bx * (V[s, 0] - V[i0, 0]) + by * (V[s, 1] - V[i0, 1]) + bz * (V[s, 2] - V[i0, 2])
        if da * da + db * db > best:
            best, i2 = da * da + db * db, s
    if not best > (100.0 * tol) ** 2:
        return False, 0.0, 0.0, hmin  # collinear, to the tolerance
    if not plane(V, i0, i1, i2, fn, fd, fe, 0):
        return False, 0.0, 0.0, hmin
    hp = _query(XL, mL, XR, mR, fn[0, 0], fn[0, 1], fn[0, 2], V, VP, 10)
    hm = _query(XL, mL, XR, mR, -fn[0, 0], -fn[0, 1], -fn[0, 2], V, VP, 11)
    hmin = min(hmin, hp, hm)
    i3 = 10 if hp - fd[0] >= hm + fd[0] else 11
    if not max(hp - fd[0], hm + fd[0]) > 100.0 * tol:
        return False, 0.0, 0.0, hmin  # flat, to the tolerance (hmin ≤ its half-thickness)
    if not start_tetrahedron(V, i0, i1, i2, i3, fv, nb, fn, fd, fe, alive, mark):
        return False, 0.0, 0.0, hmin
    for v in (i0, i1, i2, i3):
        vstamp[v] = 0
        seen[VP[v, 0], VP[v, 1]] = stamp
    nv = 12  # vertex slots in use (0..11 hold the initial queries)
    top = 4  # facet slots in use: [0, top); dead ones are recycled via the stack `free`
    nfree = 0
    r = hi = np.inf
    for rnd in range(1, VM + 1):
        f0, r = nearest_facet(alive, fd, top)
        if nv >= VM:
            return False, 0.0, 0.0, hmin
        eye = nv  # support point of W in its normal direction
        hi = _query(XL, mL, XR, mR, fn[f0, 0], fn[f0, 1], fn[f0, 2], V, VP, eye)
        hmin = min(hmin, hi)
        if hi - fd[f0] <= tol:
            break  # f0 supports W
        if seen[VP[eye, 0], VP[eye, 1]] == stamp:  # a vertex of K above a facet of K
            return False, 0.0, 0.0, hmin
        vstamp[eye] = 0
        ok, nfree, top = add_vertex(V, fv, nb, fn, fd, fe, alive, mark, vstamp, stk, f0, eye, rnd, tol, nfree, top)
        if not ok:
            return False, 0.0, 0.0, hmin
        seen[VP[eye, 0], VP[eye, 1]] = stamp
        nv += 1
    else:
        return False, 0.0, 0.0, hmin
    ok, lo = closed_surface_lo(V, fv, nb, fd, fe, alive, top)
    if not ok:
        return False, 0.0, 0.0, hmin
    return True, r, lo, hmin


@nrt_free
def minkowski_radius2(XL, mL, XR, mR, tol, work):
    """Nearest edge line of conv(XL[:mL] ⊕ XR[:mR]) (D = 2) → (ok, r, lo, hi) (N): hull.py's
    ``_radius2`` (a CCW ring grown by the support point of the nearest edge's normal) on
    support queries; arguments and results as :func:`minkowski_radius3`'s, with (≥ m, 2) sets.
    """
    V, VP, seen, cnt = work[1], work[2], work[3], work[4]
    nxt, prv, ux, uy, ed, ee = work[14], work[15], work[16], work[17], work[18], work[19]
    VM = V.shape[0]
    if mL < 1 or mR < 1 or mL > seen.shape[0] or mR > seen.shape[1]:
        return False, 0.0, 0.0, np.inf
    cnt[0] += 1
    stamp = cnt[0]
    hmin = np.inf
    for s in range(4):  # slots 0..3: −x, +x, −y, +y
        sg = 1.0 if s % 2 == 1 else -1.0
        hmin = min(hmin, _query(XL, mL, XR, mR, sg if s < 2 else 0.0, sg if s >= 2 else 0.0, 0.0, V, VP, s))
    i0, i1 = (0, 1) if (V[1, 0] - V[0, 0]) >= (V[3, 1] - V[2, 1]) else (2, 3)
    dx, dy = V[i1, 0] - V[i0, 0], V[i1, 1] - V[i0, 1]
    ln = np.sqrt(dx * dx + dy * dy)
    if not ln > 100.0 * tol:
        return False, 0.0, 0.0, hmin  # a point, to the tolerance
    hp = _query(XL, mL, XR, mR, -dy / ln, dx / ln, 0.0, V, VP, 4)  # slots 4, 5: ± the line's normal
    hm = _query(XL, mL, XR, mR, dy / ln, -dx / ln, 0.0, V, VP, 5)
    hmin = min(hmin, hp, hm)
    cp = dx * (V[4, 1] - V[i0, 1]) - dy * (V[4, 0] - V[i0, 0])
    cm = dx * (V[5, 1] - V[i0, 1]) - dy * (V[5, 0] - V[i0, 0])
    best, i2 = (cp, 4) if abs(cp) >= abs(cm) else (cm, 5)
    if not abs(best) > 100.0 * tol * ln:
        return False, 0.0, 0.0, hmin  # collinear, to the tolerance (hmin ≤ its half-width)
    if best < 0.0:
        i1, i2 = i2, i1  # counter-clockwise
    ring = (i0, i1, i2)
    for k in range(3):
        v, w = ring[k], ring[(k + 1) % 3]
        nxt[v] = w
        prv[w] = v
        seen[VP[v, 0], VP[v, 1]] = stamp
        if not edge(V, v, w, ux, uy, ed, ee):
            return False, 0.0, 0.0, hmin
    nr = 3  # vertices on the ring
    nv = 6  # vertex slots in use (0..5 hold the initial queries)
    start = i0
    r = hi = np.inf
    for _ in range(VM + 1):
        v0, r = nearest_edge(nxt, ed, start, nr)
        if nv >= VM:
            return False, 0.0, 0.0, hmin
        eye = nv  # support point of W in its normal direction
        hi = _query(XL, mL, XR, mR, ux[v0], uy[v0], 0.0, V, VP, eye)
        hmin = min(hmin, hi)
        if hi - ed[v0] <= tol:
            break
        if seen[VP[eye, 0], VP[eye, 1]] == stamp:  # a vertex above an edge: not convex
            return False, 0.0, 0.0, hmin
        a, b, gone = visible_chain(V, eye, v0, nxt, prv, ux, uy, ed, nr, tol)
        if a == b or gone >= nr - 1:
            return False, 0.0, 0.0, hmin
        nxt[a], prv[eye], nxt[eye], prv[b] = eye, a, b, eye
        seen[VP[eye, 0], VP[eye, 1]] = stamp
        nv += 1
        nr -= gone - 1
        start = a
        if not (edge(V, a, eye, ux, uy, ed, ee) and edge(V, eye, b, ux, uy, ed, ee)):
            return False, 0.0, 0.0, hmin
    else:
        return False, 0.0, 0.0, hmin
    ok, lo = ring_lo(nxt, ed, ee, start, nr)
    if not ok:
        return False, 0.0, 0.0, hmin
    return True, r, lo, hmin


@nrt_free("UniTuple(float64, 4)(float64[:, ::1], int64, int64)")
def _column(X, m, a):
    """min, max, sum and sum of squares of X[:m, a]."""
    lo, hi, s, s2 = np.inf, -np.inf, 0.0, 0.0
    for i in range(m):
        v = X[i, a]
        lo = min(lo, v)
        hi = max(hi, v)
        s += v
        s2 += v * v
    return lo, hi, s, s2


@nrt_free
def pose_minkowski_radius(XL, mL, XR, mR, D, rel_tol, work):
    """ball_radius of the enumerated XL[:mL] ⊕ XR[:mR] (D = 2, 3; no NaN rows; N) →
    (fallback, r): fallback True means "use the explicit path", r is final otherwise.

    The rules are the module docstring's; ``work`` is :func:`minkowski_work`'s, with
    capacities ≥ (mL, mR)."""
    if mL < 1 or mR < 1 or mL * mR < D + 1:
        return False, 0.0
    scale = 0.0
    q2 = qa = 0.0  # Σ over pairs of |a + b|² and its error scale (flatness band below)
    for a in range(D):
        loL, hiL, sL, sqL = _column(XL, mL, a)
        loR, hiR, sR, sqR = _column(XR, mR, a)
        lo, hi = loL + loR, hiL + hiR  # the sum's box (rounding is monotone: exact)
        if lo >= 0.0 or hi <= 0.0:  # origin not strictly inside the bounding box
            return False, 0.0
        scale = max(scale, abs(lo), abs(hi))
        q2 += mR * sqL + mL * sqR + 2.0 * sL * sR
        qa += mR * sqL + mL * sqR + 2.0 * abs(sL * sR)
    if not (np.isfinite(scale) and np.isfinite(qa)):
        return True, 0.0
    tol = HULL_TOL * scale
    if D == 3:
        ok, r, lo, hi = minkowski_radius3(XL, mL, XR, mR, tol, work)
    else:
        ok, r, lo, hi = minkowski_radius2(XL, mL, XR, mR, tol, work)
    # r_true ∈ [lo, hi] (hi even when the hull failed), qhull's radius within its roundoff
    # of r_true: decide the threshold with a margin for both
    thr = rel_tol * scale
    margin = 1e-12 * scale + 16.0 * EPS * scale
    if hi < thr - margin:
        return False, 0.0
    if not ok:
        return True, 0.0
    # ball_radius's flatness rule on the M ≤ mL·mR distinct sums, σ_min ≤ thr·√M, cannot
    # fire when σ_min ≥ √2·lo clears it by numpy's eigenvalue error: the band of
    # kernels.scoring._flat with tr(S) ≤ Σ|x|² ≤ Σ over pairs |a + b|² (q2, rounded up)
    M = float(mL) * float(mR)
    thf = thr * np.sqrt(M)
    tr = min(q2 + 1e-9 * qa, M * D * scale * scale)
    band = 2.0 * ((M + 32.0) * EPS * tr + M * D * ((M + 2.0) * EPS * scale) ** 2) + 8.0 * EPS * thf * thf
    if lo > thr + margin and hi - lo <= ACCURACY and 2.0 * lo * lo > thf * thf + band:
        return False, r
    return True, 0.0
