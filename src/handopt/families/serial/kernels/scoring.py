"""Numba kernels of the fast scoring path: wrenches at test poses, caged flags at test
poses (the flood of :mod:`handopt.families.serial.kernels.caging`) and certified ball radii
(:mod:`handopt.families.serial.kernels.hull`), with the flags that send a pose back to
:func:`handopt.families.serial.ball.ball_radius`.

The public wrappers, and why their results equal the reference path's, are in
:mod:`handopt.families.serial.scoring`.
"""
from __future__ import annotations

import numpy as np

from handopt.families.serial.kernels.caging import _border, _flood, _neighbours
from handopt.families.serial.kernels.hull import EPS, _radius2, _radius3, hull_work
from handopt.jit import kernel, nrt_free

__all__ = ["REL_TOL", "HULL_TOL", "ACCURACY"]

REL_TOL = 1e-7  # ball_radius's default, which _scores uses
HULL_TOL = 32.0 * EPS  # × the largest coordinate: "inside the hull" tolerance of the kernels
ACCURACY = 5e-13  # N: certified radii must be this tight (half the 1e-12 contract), else qhull


@nrt_free
def pose_wrenches(E, feas, i, j, t, hx, hy, ht, inv_L, D, W, ok):
    """Wrenches of every command at pose (i, j, t) into W (C, D) (N); ok[c] False where
    :func:`handopt.families.serial.wrench.wrench_field` would give a NaN row. Same rule and
    arithmetic as :func:`handopt.families.serial.kernels.wrench._diff`."""
    C, nx, ny, nt = E.shape
    tm = (t - 1) % nt
    tp = (t + 1) % nt
    # which neighbours exist is the same for all commands
    okm0 = i > 0 and feas[i - 1, j, t]
    okp0 = i < nx - 1 and feas[i + 1, j, t]
    okm1 = j > 0 and feas[i, j - 1, t]
    okp1 = j < ny - 1 and feas[i, j + 1, t]
    okm2 = feas[i, j, tm]
    okp2 = feas[i, j, tp]
    for c in range(C):
        e0 = E[c, i, j, t]
        ok[c] = True
        for a in range(D):
            if a == 0:
                okm, okp, h = okm0, okp0, hx
                em = E[c, i - 1, j, t] if okm else 0.0
                ep = E[c, i + 1, j, t] if okp else 0.0
            elif a == 1:
                okm, okp, h = okm1, okp1, hy
                em = E[c, i, j - 1, t] if okm else 0.0
                ep = E[c, i, j + 1, t] if okp else 0.0
            else:
                okm, okp, h = okm2, okp2, ht
                em = E[c, i, j, tm]
                ep = E[c, i, j, tp]
            if okm and okp:
                g = (ep - em) / (2.0 * h)
            elif okp:
                g = (ep - e0) / h
            elif okm:
                g = (e0 - em) / h
            else:
                g = np.nan
            if np.isnan(g):
                ok[c] = False
                break
            W[c, a] = -g * (inv_L if a == 2 else 1.0)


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
def _gather(W, ok, caged, p, which, D, X):
    """Copy into X the valid wrenches W[c] (``ok[c]``), only the caged ones at test pose p
    when ``which`` is 1; returns their count (see :func:`_nonzero_rows` for why a call)
    and, when ``which`` is 1, whether any command is caged at p (valid or not)."""
    m = 0
    any_caged = False
    for c in range(W.shape[0]):
        if which == 1 and caged[c, p]:
            any_caged = True
        if ok[c] and (which == 0 or caged[c, p]):
            for a in range(D):
                X[m, a] = W[c, a]
            m += 1
    return m, any_caged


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
    nbr = _neighbours(feas, nx, ny, nt)
    border = _border(feas, nx, ny, nt)
    B = np.empty(Pall)
    seen = np.empty(Pall, np.uint8)
    queue = np.empty(Pall, np.int32)
    hk = np.empty(6 * Pall + 1)
    hv = np.empty(6 * Pall + 1, np.int32)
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
def score_poses(E, feas, ti, tj, tt, hx, hy, ht, inv_L, D, caged, rel_tol):
    """Per test pose: radius, caged radius (N), cageable, feasible, fallback bits
    (1: radius, 2: caged radius must come from ball_radius)."""
    C = E.shape[0]
    P = ti.shape[0]
    r = np.zeros(P)
    rc = np.zeros(P)
    cg = np.zeros(P, np.bool_)
    fe = np.zeros(P, np.bool_)
    fb = np.zeros(P, np.int8)
    W = np.empty((C, D))
    ok = np.empty(C, np.bool_)
    X = np.empty((C, D))
    Y = np.empty((C, D))
    work = hull_work(C)
    for p in range(P):
        i, j, t = ti[p], tj[p], tt[p]
        if not feas[i, j, t]:
            continue
        fe[p] = True
        pose_wrenches(E, feas, i, j, t, hx, hy, ht, inv_L, D, W, ok)
        for which in range(2):  # all commands, then the caged ones
            m, any_caged = _gather(W, ok, caged, p, which, D, X)
            if any_caged:
                cg[p] = True
            if which == 1 and not cg[p]:
                break
            back, v = pose_radius(X, m, D, rel_tol, Y, work)
            if which == 0:
                r[p] = v
            else:
                rc[p] = v
            if back:
                fb[p] |= 1 << which
    return r, rc, cg, fe, fb
