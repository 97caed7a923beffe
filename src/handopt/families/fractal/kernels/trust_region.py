"""Projected trust-region Newton for the fractal grasp's stiff, non-convex potentials.

The exact trust-region subproblem is solved in the Hessian's eigenbasis, so steps follow
negative curvature and a symmetric start does not stay on a saddle; the region is an
ellipsoid with semi-axes Δ·``box`` in the caller's scaled variables, so that no step moves
a fingertip more than a few mm (see :mod:`handopt.families.fractal.grasp`). L-BFGS-B is a
fallback, bounded to a few trust boxes, for when the trust region collapses short of
convergence.

Two implementations of the Newton iteration: :func:`_newton`, in Python over any
objective, and :func:`newton_grasp`, compiled, over the grasp potential only
(:func:`handopt.families.fractal.kernels.potential.objective`). A solve makes hundreds of small steps
(some 30 variables at depth 4), where the Python one spent three quarters of its time
around the arithmetic. The compiled one takes the same steps: its vector products are
BLAS calls (ddot, dgemv) as numpy's are, through SciPy's OpenBLAS rather than numpy's,
and on the machine it was written on every float agreed (``tests/test_fractal.py``
checks the two against each other). A grasp evaluation is 3.5× (depth 4) to 10× (depth
2) faster. The grasp solver uses the compiled one; the Python one is its reference.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize

from handopt.families.fractal.kernels.potential import objective
from handopt.jit import kernel

__all__ = ["minimise", "minimise_grasp", "newton_grasp", "MAX_ITER"]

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
        if fr.size == 0:  # every variable held by a bound: a KKT point
            return z, True, it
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


def minimise(fun, z0, lo, hi, box, gtol, stop=None, newton=None):
    """Newton; if its line search stalls short of convergence, L-BFGS-B then Newton again.

    ``newton(z)`` → (z, converged, iterations) replaces :func:`_newton` (the compiled
    solver of :func:`minimise_grasp`); ``fun`` then serves L-BFGS-B only."""
    if newton is None:
        newton = lambda z_: _newton(fun, z_, lo, hi, box, gtol, stop=stop)  # noqa: E731
    z, conv, it = newton(z0)
    if not conv and it < MAX_ITER and not (stop is not None and stop(z)):
        z = _lbfgsb(fun, z, lo, hi, box)
        z, conv, it2 = newton(z)
        it += it2
    return z, conv, it


# ------------------------------------------------------------------ the compiled solver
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
def _escaped(z, sc, q0, stop_at):
    """Has the object (z's first two variables, scaled by sc) gone ``stop_at`` from q0?"""
    return stop_at > 0.0 and math.hypot(z[0] * sc[0] - q0[0], z[1] * sc[1] - q0[1]) >= stop_at


@kernel
def _clip(z, lo, hi):
    out = np.empty(z.shape[0])
    for i in range(z.shape[0]):
        out[i] = min(max(z[i], lo[i]), hi[i])
    return out


@kernel
def newton_grasp(z0, lo, hi, box, gtol, maxit, stop_at, u0, cols, sc, hand, shp):
    """:func:`_newton` on the grasp objective (:func:`handopt.families.fractal.kernels.potential.objective`
    with u0, cols, sc, hand, shp), compiled: the same steps (its vector products are BLAS
    calls, as numpy's are); ``stop_at`` > 0 ends it when the object has moved that far
    from u0's pose. Returns (z, converged, iterations)."""
    m = z0.shape[0]
    q0 = u0[:3]
    z = _clip(z0, lo, hi)
    delta = 1.0
    U, g, H = objective(2, z, u0, cols, sc, hand, shp)
    it = 0
    fr = np.empty(m, dtype=np.int64)
    while it < maxit:
        if _escaped(z, sc, q0, stop_at):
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
        w, V = np.linalg.eigh(A)
        wmax = 1e-30
        for i in range(nf):
            wmax = max(wmax, abs(w[i]))
        if gfree <= gtol and w[0] >= -_NEG_CURV * wmax:
            return z, True, it
        c = np.dot(V.T, gy)
        while it < maxit:
            it += 1
            sy = _tr_step(w, c, delta)
            Vs = np.dot(V, sy)
            dz = np.zeros(m)
            for i in range(nf):
                dz[fr[i]] = Vs[i] * B[i]
            zn = _clip(z + dz, lo, hi)
            dz = zn - z
            pred = -(np.dot(g, dz) + 0.5 * np.dot(dz, np.dot(H, dz)))
            Un, gn, Hn = objective(2, zn, u0, cols, sc, hand, shp)
            rho = (U - Un) / pred if pred > 0 else -1.0
            nsy = math.sqrt(np.dot(sy, sy))  # as np.linalg.norm computes it
            if rho < 0.25:
                delta = 0.25 * nsy if rho < 0 or pred <= 0 else 0.5 * delta
            elif rho > 0.75 and nsy > 0.9 * delta:
                delta = min(2.0 * delta, 1.0)
            if rho > 1e-4 and Un < U:
                z, U, g, H = zn, Un, gn, Hn
                break
            if 0.0 < pred < _RESOLVE * abs(U):
                if _proj_gmax_c(zn, gn, lo, hi) < _proj_gmax_c(z, g, lo, hi):
                    z, U, g, H = zn, Un, gn, Hn
                    break
            if delta < 1e-12:
                return z, gfree <= 100 * gtol, it
    return z, _proj_gmax_c(z, g, lo, hi) <= gtol, it


def minimise_grasp(z0, lo, hi, box, gtol, problem, stop_at=-1.0):
    """:func:`minimise` of the grasp potential in one stage's variables, with the compiled
    Newton (:func:`newton_grasp`). ``problem`` is (u0, cols, sc, hand, shp) of
    :func:`handopt.families.fractal.kernels.potential.objective`; ``stop_at`` as :func:`newton_grasp`'s."""
    u0, cols, sc, hand, shp = problem
    fun = lambda z, order: objective(order, z, u0, cols, sc, hand, shp)[:order + 1]  # noqa: E731
    stop = lambda z: bool(_escaped(z, sc, u0[:3], stop_at))  # noqa: E731
    newton = lambda z: newton_grasp(np.ascontiguousarray(z, dtype=float), lo, hi, box, gtol, MAX_ITER,  # noqa: E731
                                    float(stop_at), u0, cols, sc, hand, shp)
    return minimise(fun, z0, lo, hi, box, gtol, stop=stop, newton=newton)
