"""Numba kernels of the fast scoring path: caged flags at test poses (the flood of
:mod:`handopt.families.serial.kernels.caging`), certified ball radii of the Minkowski wrench
sets (:mod:`handopt.families.serial.kernels.minkowski`) and of the caged pairs' wrenches
(:mod:`handopt.families.serial.kernels.hull`), with the flags that send a pose back to the
explicit path.

The public wrappers, and why their results equal the reference path's, are in
:mod:`handopt.families.serial.scoring`.
"""
from __future__ import annotations

import numpy as np

from handopt.families.serial.kernels.caging import _flood, flood_work
from handopt.families.serial.kernels.hull import EPS, _radius2, _radius3, hull_work
from handopt.families.serial.kernels.minkowski import minkowski_work, pose_minkowski_radius
from handopt.jit import kernel, nrt_free

__all__ = ["REL_TOL", "HULL_TOL", "ACCURACY"]

REL_TOL = 1e-7  # ball_radius's default, which _scores uses
HULL_TOL = 32.0 * EPS  # × the largest coordinate: "inside the hull" tolerance of the kernels
ACCURACY = 5e-13  # N: certified radii must be this tight (half the 1e-12 contract), else qhull


@kernel
def _jacobi_min(S, D):
    """Smallest eigenvalue of the symmetric D×D matrix S (D = 2, 3), backward stable."""
    if D == 2:
        a, b, c = S[0, 0], S[0, 1], S[1, 1]
        return 0.5 * (a + c) - np.sqrt(0.25 * (a - c) ** 2 + b * b)
    A = S.copy()
    for _ in range(12):  # cyclic Jacobi: quadratic convergence, ~4 sweeps suffice
        off = A[0, 1] ** 2 + A[0, 2] ** 2 + A[1, 2] ** 2
        if off <= (EPS * (abs(A[0, 0]) + abs(A[1, 1]) + abs(A[2, 2]))) ** 2:
            break
        for p, q in ((0, 1), (0, 2), (1, 2)):
            if A[p, q] == 0.0:
                continue
            th = (A[q, q] - A[p, p]) / (2.0 * A[p, q])
            tt = (1.0 if th >= 0 else -1.0) / (abs(th) + np.sqrt(th * th + 1.0))
            cs = 1.0 / np.sqrt(tt * tt + 1.0)
            sn = tt * cs
            for k in range(3):  # A ← Jᵀ A J
                akp, akq = A[k, p], A[k, q]
                A[k, p], A[k, q] = cs * akp - sn * akq, sn * akp + cs * akq
            for k in range(3):
                apk, aqk = A[p, k], A[q, k]
                A[p, k], A[q, k] = cs * apk - sn * aqk, sn * apk + cs * aqk
    return min(A[0, 0], A[1, 1], A[2, 2])


@kernel
def _flat(X, m, D, scale, rel_tol):
    """ball_radius's flatness rule, σ_min(X − mean) ≤ rel_tol·scale·√m: 1 flat, 0 not,
    2 too close to call (numpy's own rounding could go either way)."""
    mu = np.zeros(D)
    for k in range(m):
        for a in range(D):
            mu[a] += X[k, a]
    for a in range(D):
        mu[a] /= m
    S = np.zeros((D, D))
    for k in range(m):
        for a in range(D):
            ca = X[k, a] - mu[a]
            for b in range(a, D):
                S[a, b] += ca * (X[k, b] - mu[b])
    tr = 0.0
    for a in range(D):
        tr += S[a, a]
        for b in range(a):
            S[a, b] = S[b, a]
    lam = _jacobi_min(S, D)
    thr = rel_tol * scale * np.sqrt(m)
    # error bound of either λ (dot products of length m, centring, eigen solver):
    # |Δλ| ≤ (m + 32)·ε·tr(S) + m·D·((m + 2)·ε·scale)²; both sides together:
    band = (2.0 * ((m + 32) * EPS * tr + m * D * ((m + 2) * EPS * scale) ** 2)
            + 8.0 * EPS * thr * thr)
    if lam < thr * thr - band:
        return 1
    if lam > thr * thr + band:
        return 0
    return 2


@nrt_free
def _nonzero_rows(X, m, D, Y):
    """Copy the rows of X[:m] that are not exactly 0 into Y; returns their count.

    A counter returned from a call, not a loop counter starting at the literal 0: numba
    would compile the callee once more for ``Literal[int](0)`` while it types the loop."""
    k = 0
    for i in range(m):
        if X[i, 0] != 0.0 or X[i, 1] != 0.0 or (D == 3 and X[i, 2] != 0.0):
            for a in range(D):
                Y[k, a] = X[i, a]
            k += 1
    return k


@nrt_free
def _gather_caged(XL, rowL, XR, rowR, caged, p, D, X):
    """Copy into X the wrenches w_L(c_L) + w_R(c_R) of the sampled pairs caged at test pose
    p; returns their count (a counter returned from a call: see :func:`_nonzero_rows`)."""
    m = 0
    for c in range(caged.shape[0]):
        if caged[c, p] and rowL[p, c] >= 0 and rowR[p, c] >= 0:
            for a in range(D):
                X[m, a] = XL[rowL[p, c], a] + XR[rowR[p, c], a]
            m += 1
    return m


@kernel
def pose_radius(X, m, D, rel_tol, Y, work):
    """ball_radius of X[:m] (no NaN rows) → (fallback, r): fallback True means "ask
    ball_radius", r is final otherwise. Y is a work buffer like X."""
    if m < D + 1:
        return False, 0.0
    scale = 0.0
    for a in range(D):
        lo, hi = np.inf, -np.inf
        for k in range(m):
            v = X[k, a]
            lo = min(lo, v)
            hi = max(hi, v)
            scale = max(scale, abs(v))
        if lo >= 0.0 or hi <= 0.0:  # origin not strictly inside the bounding box
            return False, 0.0
    if not np.isfinite(scale):
        return True, 0.0
    # exact zero wrenches (commands that do not touch the object: often a third of them)
    # are the origin itself: never a vertex when the origin is strictly inside, and when
    # it is not, the radius is 0 with or without them. The hull skips them.
    k = _nonzero_rows(X, m, D, Y)
    if k < D + 1:
        return False, 0.0  # the origin is a vertex of conv W
    tol = HULL_TOL * scale
    ok, r, lo, hi = _radius3(Y, k, tol, work) if D == 3 else _radius2(Y, k, tol)
    # flatness (σ_min ≤ rel_tol·scale·√m) needs no eigenvalue when the hull already proves
    # σ_min ≥ r_true ≥ lo far above it (the band of _flat, with tr(S) ≤ m·D·scale²)
    thf = rel_tol * scale * np.sqrt(m)
    band = (2.0 * ((m + 32) * EPS * m * D * scale * scale + m * D * ((m + 2) * EPS * scale) ** 2)
            + 8.0 * EPS * thf * thf)
    if not (ok and lo > 0.0 and lo * lo > thf * thf + band):
        fl = _flat(X, m, D, scale, rel_tol)
        if fl != 0:
            return fl == 2, 0.0
    if not ok:
        return True, 0.0
    # the true radius is in [lo, hi] (to rounding, see hull.py); qhull's is within its own
    # roundoff of it. Decide the threshold only with a margin for both.
    thr = rel_tol * scale
    margin = 1e-12 * scale + 16.0 * EPS * scale
    if hi < thr - margin:
        return False, 0.0
    if lo > thr + margin and hi - lo <= ACCURACY:
        return False, r
    return True, 0.0


@kernel
def caged_at(E, feas, nx, ny, nt, tidx, eps):
    """Caged flags (C, P) at the flat pose indices ``tidx``: feasible and B − E ≥ eps."""
    C, Pall = E.shape
    nbr, border, seen, queue, hk, hv = flood_work(feas, nx, ny, nt)
    B = np.empty(Pall)
    slot = np.full(Pall, -1, np.int64)  # pose → its index in tidx
    for k in range(tidx.shape[0]):
        slot[tidx[k]] = k
    out = np.zeros((C, tidx.shape[0]), np.bool_)
    for c in range(C):
        e = E[c]
        nrest = _flood(e, nbr, border, B, seen, queue, hk, hv)
        if eps > 0.0:
            # B = E exactly at the poses phase 1 settled: B − E = 0 < eps there, so only
            # the rest can be caged (infinite energies never are: inf − inf is NaN)
            for k in range(nrest):
                q = queue[k]
                if slot[q] >= 0:
                    out[c, slot[q]] = feas[q] and B[q] - e[q] >= eps
        else:
            for k in range(tidx.shape[0]):
                q = tidx[k]
                out[c, k] = feas[q] and B[q] - e[q] >= eps
    return out


@kernel
def score_sets(feas, XL, offL, rowL, XR, offR, rowR, caged, D, rel_tol, free):
    """Per test pose: the radius of W_L ⊕ W_R, the caged radius (N), cageable, feasible
    and fallback bits (1: radius, 2: caged radius must come from the explicit path).

    ``feas`` (T,) bool; ``XL``/``XR`` (M, D) the fingers' distinct wrenches with offsets
    (T + 1,) and sampled-command rows (T, C); ``caged`` (C, T) bool. Without ``free``
    the radius is computed only at cageable poses (0 elsewhere)."""
    T = feas.shape[0]
    C = caged.shape[0]
    r = np.zeros(T)
    rc = np.zeros(T)
    cg = np.zeros(T, np.bool_)
    fe = np.zeros(T, np.bool_)
    fb = np.zeros(T, np.int8)
    X = np.empty((max(C, 1), D))
    Y = np.empty((max(C, 1), D))
    work = hull_work(max(C, 1))
    mL = 1
    mR = 1
    for p in range(T):
        mL = max(mL, offL[p + 1] - offL[p])
        mR = max(mR, offR[p + 1] - offR[p])
    mwork = minkowski_work(mL, mR)
    for p in range(T):
        if not feas[p]:
            continue
        fe[p] = True
        for c in range(C):
            if caged[c, p]:
                cg[p] = True
                break
        if free or cg[p]:
            back, v = pose_minkowski_radius(XL[offL[p]:offL[p + 1]], offL[p + 1] - offL[p],
                                            XR[offR[p]:offR[p + 1]], offR[p + 1] - offR[p], D, rel_tol, mwork)
            r[p] = v
            if back:
                fb[p] |= 1
        if not cg[p]:
            continue
        m = _gather_caged(XL, rowL, XR, rowR, caged, p, D, X)
        back, v = pose_radius(X, m, D, rel_tol, Y, work)
        rc[p] = v
        if back:
            fb[p] |= 2
    return r, rc, cg, fe, fb
