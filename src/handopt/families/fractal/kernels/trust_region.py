"""Compiled projected trust-region Newton on the fractal grasp potential.

:func:`newton_grasp` is the Newton iteration of :func:`handopt.families.fractal.solver._newton`
over the grasp objective only (:func:`handopt.families.fractal.kernels.potential.objective`),
compiled: a solve makes hundreds of small steps (some 30 variables at depth 4), where the
Python one spent three quarters of its time around the arithmetic. It takes the same
steps: its vector products are BLAS calls (ddot, dgemv) as numpy's are, through SciPy's
OpenBLAS rather than numpy's, and on the machine it was written on every float agreed
(``tests/test_fractal.py`` checks the two against each other). A grasp evaluation is 3.5×
(depth 4) to 10× (depth 2) faster. The Python iteration calls the same :func:`symmetric_eigh` and
:func:`trust_region_step`. The public solver, with its L-BFGS-B fallback, is
:mod:`handopt.families.fractal.solver`.
"""
from __future__ import annotations

import math

import numpy as np

from handopt.families.fractal.kernels.potential import objective
from handopt.jit import kernel

__all__ = ["newton_grasp"]

NEG_CURV = 1e-7          # relative curvature below which a stationary point is a saddle
RESOLVE = 1e-13          # predicted decreases below this share of |U| are lost in its rounding


@kernel
def symmetric_eigh(A):
    """Eigenvalues (ascending) and eigenvectors of the symmetric A (m, m), block by block.

    A grasp Hessian couples only the joints on the chains of touching tips (and the
    object, and the actuator) with each other; every other joint has its spring k_s
    alone on the diagonal. The variables fall into connected blocks of the graph of
    non-zero off-diagonal entries, each block is decomposed on its own (LAPACK, compiled)
    and a 1 × 1 block is its own eigenpair: the same decomposition as one call on A, at a
    fraction of the cost (an eigh of the 33 variables of depth 4 took most of a Newton
    step; a few touching tips couple a dozen). Ties are ordered by block, then by LAPACK.
    """
    m = A.shape[0]
    label = np.full(m, -1, dtype=np.int64)
    members = np.empty(m, dtype=np.int64)
    starts = np.zeros(m + 1, dtype=np.int64)
    nb = 0
    top = 0
    for i0 in range(m):  # breadth-first labelling of the blocks
        if label[i0] >= 0:
            continue
        label[i0] = nb
        head = top
        members[top] = i0
        top += 1
        while head < top:
            i = members[head]
            head += 1
            for j in range(m):
                if label[j] < 0 and A[i, j] != 0.0:
                    label[j] = nb
                    members[top] = j
                    top += 1
        nb += 1
        starts[nb] = top
    w = np.empty(m)
    V = np.zeros((m, m))
    for b in range(nb):
        lo, hi = starts[b], starts[b + 1]
        k = hi - lo
        if k == 1:
            i = members[lo]
            w[lo] = A[i, i]
            V[i, lo] = 1.0
            continue
        sub = np.empty((k, k))
        for r in range(k):
            for c in range(k):
                sub[r, c] = A[members[lo + r], members[lo + c]]
        ws, Vs = np.linalg.eigh(sub)
        for c in range(k):
            w[lo + c] = ws[c]
            for r in range(k):
                V[members[lo + r], lo + c] = Vs[r, c]
    order = np.argsort(w, kind="mergesort")
    return w[order].copy(), np.ascontiguousarray(V[:, order])


@kernel
def _step_norm(w, c, lam):
    t = 0.0
    for i in range(w.shape[0]):
        x = c[i] / max(w[i] + lam, 1e-300)
        t += x * x
    return math.sqrt(t)


@kernel
def trust_region_step(w, c, delta):
    """Minimiser of cᵀs + ½ sᵀ diag(w) s over |s| ≤ delta (eigen-coordinates; Moré–Sorensen).

    Compiled: the bisection on λ evaluates |s(λ)| some 40 times per step, which in numpy
    took 40 % of a grasp solve."""
    m = w.shape[0]
    s = np.empty(m)
    lo = max(0.0, -w[0])
    if lo == 0.0 and w[0] > 0.0 and _step_norm(w, c, 0.0) <= delta:
        for i in range(m):
            s[i] = -c[i] / max(w[i], 1e-300)
        return s
    # hard case: the negative mode is (nearly) orthogonal to the gradient
    eps = 1e-12 * max(1.0, abs(w[m - 1]))
    if _step_norm(w, c, lo + eps) <= delta:
        t = 0.0
        for i in range(1, m):
            s[i] = -c[i] / max(w[i] + lo + eps, 1e-300)
            t += s[i] * s[i]
        s[0] = math.sqrt(max(delta * delta - t, 0.0))
        return s
    cn = 0.0
    for i in range(m):
        cn += c[i] * c[i]
    hi = lo + math.sqrt(cn) / delta + abs(w[m - 1]) + 1.0
    lam_lo = lo + eps
    for _ in range(100):  # |s(λ)| is monotone decreasing in λ: bisect
        lam = 0.5 * (lam_lo + hi)
        if _step_norm(w, c, lam) > delta:
            lam_lo = lam
        else:
            hi = lam
        if hi - lam_lo <= 1e-10 * hi:
            break
    for i in range(m):
        s[i] = -c[i] / (w[i] + hi)
    return s


@kernel(inline="always")
def _held_one(z, g, lo, hi):
    return (z <= lo + 1e-12 and g > 0) or (z >= hi - 1e-12 and g < 0)


@kernel
def _proj_gmax_c(z, g, lo, hi):
    t = 0.0
    for i in range(z.shape[0]):
        if not _held_one(z[i], g[i], lo[i], hi[i]):
            t = max(t, abs(g[i]))
    return t


@kernel
def escaped(z, sc, q0, stop_at):
    """Has the object (z's first two variables, scaled by sc) gone ``stop_at`` from q0?"""
    return stop_at > 0.0 and math.hypot(z[0] * sc[0] - q0[0], z[1] * sc[1] - q0[1]) >= stop_at


@kernel
def _clip(z, lo, hi):
    out = np.empty(z.shape[0])
    for i in range(z.shape[0]):
        out[i] = min(max(z[i], lo[i]), hi[i])
    return out


@kernel
def newton_grasp(z0, lo, hi, box, gtol, maxit, stop_at, u_floor, u0, cols, sc, hand, shp):
    """:func:`handopt.families.fractal.solver._newton` on the grasp objective
    (:func:`handopt.families.fractal.kernels.potential.objective` with u0, cols, sc, hand,
    shp), compiled: the same steps (its vector products are BLAS calls, as numpy's are).
    ``stop_at`` > 0 ends it when the object has moved that far from u0's pose, and U below
    ``u_floor`` (J) ends it too (see :func:`handopt.families.fractal.solver.stop_reason`).
    Returns (z, converged, iterations)."""
    m = z0.shape[0]
    q0 = u0[:3]
    z = _clip(z0, lo, hi)
    delta = 1.0
    # order 2, typed int64: a literal 2 would compile the potential a second time
    two = cols.shape[0] * 0 + 2
    U, g, H = objective(two, z, u0, cols, sc, hand, shp)
    it = 0
    fr = np.empty(m, dtype=np.int64)
    while it < maxit:
        if escaped(z, sc, q0, stop_at) or U < u_floor:
            return z, False, it
        nf = 0
        for i in range(m):
            if not _held_one(z[i], g[i], lo[i], hi[i]):
                fr[nf] = i
                nf += 1
        if nf == 0:
            return z, True, it
        B = np.empty(nf)
        gy = np.empty(nf)
        A = np.empty((nf, nf))
        gfree = 0.0
        for i in range(nf):
            B[i] = box[fr[i]]
            gy[i] = g[fr[i]] * B[i]
            gfree = max(gfree, abs(g[fr[i]]))
        for i in range(nf):
            for j in range(nf):
                A[i, j] = H[fr[i], fr[j]] * (B[i] * B[j])
        w, V = symmetric_eigh(A)
        wmax = 1e-30
        for i in range(nf):
            wmax = max(wmax, abs(w[i]))
        if gfree <= gtol and w[0] >= -NEG_CURV * wmax:
            return z, True, it
        c = np.dot(V.T, gy)
        while it < maxit:
            it += 1
            sy = trust_region_step(w, c, delta)
            Vs = np.dot(V, sy)
            dz = np.zeros(m)
            for i in range(nf):
                dz[fr[i]] = Vs[i] * B[i]
            zn = _clip(z + dz, lo, hi)
            dz = zn - z
            pred = -(np.dot(g, dz) + 0.5 * np.dot(dz, np.dot(H, dz)))
            Un, gn, Hn = objective(two, zn, u0, cols, sc, hand, shp)
            rho = (U - Un) / pred if pred > 0 else -1.0
            nsy = math.sqrt(np.dot(sy, sy))  # as np.linalg.norm computes it
            if rho < 0.25:
                delta = 0.25 * nsy if rho < 0 or pred <= 0 else 0.5 * delta
            elif rho > 0.75 and nsy > 0.9 * delta:
                delta = min(2.0 * delta, 1.0)
            if rho > 1e-4 and Un < U:
                z, U, g, H = zn, Un, gn, Hn
                break
            if 0.0 < pred < RESOLVE * abs(U):
                if _proj_gmax_c(zn, gn, lo, hi) < _proj_gmax_c(z, g, lo, hi):
                    z, U, g, H = zn, Un, gn, Hn
                    break
            if delta < 1e-12:
                return z, gfree <= 100 * gtol, it
    return z, _proj_gmax_c(z, g, lo, hi) <= gtol, it
