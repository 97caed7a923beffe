"""Projected trust-region Newton for the fractal grasp's stiff, non-convex potentials.

The exact trust-region subproblem is solved in the Hessian's eigenbasis, so steps follow
negative curvature and a symmetric start does not stay on a saddle; the region is an
ellipsoid with semi-axes Δ·``box`` in the caller's scaled variables, so that no step moves
a fingertip more than a few mm (see :mod:`handopt.model.fractal_grasp`). L-BFGS-B is a
fallback, bounded to a few trust boxes, for when the trust region collapses short of
convergence.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize

from handopt.jit import kernel

__all__ = ["minimise", "MAX_ITER"]

MAX_ITER = 1000           # per stage; the metrics are unchanged from 1000 to 3000 (checked at n = 3, 4)
_NEG_CURV = 1e-7          # relative curvature below which a stationary point is a saddle
_RESOLVE = 1e-13          # predicted decreases below this share of |U| are lost in its rounding


@kernel
def _eigh(A):
    # compiled LAPACK call: numpy's threaded BLAS costs ~5 ms per small eigh on a loaded host
    return np.linalg.eigh(A)


@kernel
def _step_norm(w, c, lam):
    t = 0.0
    for i in range(w.shape[0]):
        x = c[i] / max(w[i] + lam, 1e-300)
        t += x * x
    return math.sqrt(t)


@kernel
def _tr_step(w, c, delta):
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


def _held(z, g, lo, hi):
    """The variables on a bound whose gradient points outward (held by the bound)."""
    return ((z <= lo + 1e-12) & (g > 0)) | ((z >= hi - 1e-12) & (g < 0))


def _proj_gmax(z, g, lo, hi):
    """max |g| over the variables not held at a bound."""
    return float(np.max(np.abs(np.where(_held(z, g, lo, hi), 0.0, g))))


def _newton(fun, z0, lo, hi, box, gtol, maxit=MAX_ITER, stop=None):
    """Projected trust-region Newton (exact subproblem via the eigen-decomposition).

    ``fun(z, order)`` returns (U, g) for order 1 (L-BFGS-B's) and (U, g, H) for order 2,
    in scaled variables z.  The trust region is an ellipsoid with semi-axes Δ·``box`` (Δ ≤ 1), so no
    step moves a tip more than a few mm: a tip can never tunnel through the object.
    Exact trust-region steps follow negative curvature, so the result is a local minimum,
    not a saddle (a symmetric start would otherwise stay on the symmetric saddle).
    Variables on a bound whose gradient points outward are held; steps are clipped to the
    bounds and judged by the ratio of actual to predicted decrease.  Converged when the
    projected gradient is ≤ gtol and the free Hessian has no eigenvalue below
    −NEG_CURV·max|λ|.  Returns (z, converged, iterations); ``stop(z)`` may end it early.
    """
    z = np.clip(np.asarray(z0, dtype=float), lo, hi)
    delta = 1.0
    U, g, H = fun(z, 2)
    it = 0
    while it < maxit:
        if stop is not None and stop(z):
            return z, False, it
        fr = np.flatnonzero(~_held(z, g, lo, hi))
        B = box[fr]
        gy = g[fr] * B
        w, V = _eigh(np.ascontiguousarray(H[np.ix_(fr, fr)] * np.outer(B, B)))
        wmax = max(float(np.max(np.abs(w))), 1e-30)
        if np.max(np.abs(g[fr])) <= gtol and w[0] >= -_NEG_CURV * wmax:
            return z, True, it
        c = V.T @ gy
        while it < maxit:
            it += 1
            sy = _tr_step(w, c, delta)
            dz = np.zeros_like(z)
            dz[fr] = (V @ sy) * B
            zn = np.clip(z + dz, lo, hi)
            dz = zn - z
            pred = -(g @ dz + 0.5 * dz @ (H @ dz))
            # the trial with its derivatives: most trials are accepted, and one call costs
            # less than two (the value is the same as order 0's)
            trial = fun(zn, 2)
            Un = trial[0]
            rho = (U - Un) / pred if pred > 0 else -1.0
            if rho < 0.25:
                delta = 0.25 * float(np.linalg.norm(sy)) if rho < 0 or pred <= 0 else 0.5 * delta
            elif rho > 0.75 and np.linalg.norm(sy) > 0.9 * delta:
                delta = min(2.0 * delta, 1.0)
            if rho > 1e-4 and Un < U:
                z = zn
                U, g, H = trial
                break
            if 0.0 < pred < _RESOLVE * abs(U):
                # U cannot resolve this decrease (F_a·a dwarfs it): judge the step by the
                # projected gradient instead, which still falls towards the minimum
                if _proj_gmax(zn, trial[1], lo, hi) < _proj_gmax(z, g, lo, hi):
                    z = zn
                    U, g, H = trial
                    break
            if delta < 1e-12:
                conv = bool(np.max(np.abs(g[fr])) <= 100 * gtol)
                return z, conv, it
    return z, _proj_gmax(z, g, lo, hi) <= gtol, it


def _lbfgsb(fun, z0, lo, hi, box):
    # bounded to a few trust boxes around z0: an unbounded quasi-Newton line search can
    # carry a free object far along a flat (frictionless) direction or a tip through it
    lo_b, hi_b = np.maximum(lo, z0 - 10 * box), np.minimum(hi, z0 + 10 * box)
    res = minimize(lambda z: fun(z, 1)[:2], z0, jac=True, method="L-BFGS-B",
                   bounds=list(zip(lo_b, hi_b)), options={"maxiter": 500, "ftol": 1e-15, "gtol": 1e-12})
    return np.clip(res.x, lo, hi)


def minimise(fun, z0, lo, hi, box, gtol, stop=None):
    """Newton; if its line search stalls short of convergence, L-BFGS-B then Newton again."""
    z, conv, it = _newton(fun, z0, lo, hi, box, gtol, stop=stop)
    if not conv and it < MAX_ITER and not (stop is not None and stop(z)):
        z = _lbfgsb(fun, z, lo, hi, box)
        z, conv, it2 = _newton(fun, z, lo, hi, box, gtol, stop=stop)
        it += it2
    return z, conv, it
