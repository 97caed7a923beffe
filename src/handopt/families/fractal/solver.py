"""Projected trust-region Newton for the fractal grasp's stiff, non-convex potentials.

The exact trust-region subproblem is solved in the Hessian's eigenbasis, so steps follow
negative curvature and a symmetric start does not stay on a saddle; the region is an
ellipsoid with semi-axes Δ·``box`` in the caller's scaled variables, so that no step moves
a fingertip more than a few mm (see :mod:`handopt.families.fractal.grasp`). L-BFGS-B is a
fallback, bounded to a few trust boxes, for when the trust region collapses short of
convergence.

Two implementations of the Newton iteration: :func:`_newton`, in Python over any
objective, and :func:`handopt.families.fractal.kernels.trust_region.newton_grasp`,
compiled, over the grasp potential only
(:func:`handopt.families.fractal.kernels.potential.objective`), which takes the same steps
(see :mod:`handopt.families.fractal.kernels.trust_region`). The grasp solver
(:func:`minimise_grasp`) uses the compiled one; the Python one (:func:`minimise`) is its
reference.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.optimize import minimize

from handopt.families.fractal.kernels.potential import objective
from handopt.families.fractal.kernels.trust_region import (
    NEG_CURV,
    RESOLVE,
    escaped,
    newton_grasp,
    symmetric_eigh,
    trust_region_step,
)

__all__ = ["minimise", "minimise_grasp", "MAX_ITER", "StageResult", "stop_reason"]

#: Steps per Newton run. A released object can creep out over more than 1000 steps: at
#: depths 4 and 5 eight test poses of T9 and T10 were still sliding at 1000 (38 mm of
#: their 39–43 mm settle bound); by 3000 every default test pose at n = 1 … 5 has ended.
MAX_ITER = 3000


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
    −NEG_CURV·max|λ|.  Returns (z, converged, iterations); ``stop(z, U)`` (a non-empty
    string) may end it early.
    """
    z = np.clip(np.asarray(z0, dtype=float), lo, hi)
    delta = 1.0
    U, g, H = fun(z, 2)
    it = 0
    while it < maxit:
        if stop is not None and stop(z, U):
            return z, False, it
        fr = np.flatnonzero(~_held(z, g, lo, hi))
        if fr.size == 0:  # every variable held by a bound: a KKT point
            return z, True, it
        B = box[fr]
        gy = g[fr] * B
        w, V = symmetric_eigh(np.ascontiguousarray(H[np.ix_(fr, fr)] * np.outer(B, B)))
        wmax = max(float(np.max(np.abs(w))), 1e-30)
        if np.max(np.abs(g[fr])) <= gtol and w[0] >= -NEG_CURV * wmax:
            return z, True, it
        c = V.T @ gy
        while it < maxit:
            it += 1
            sy = trust_region_step(w, c, delta)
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
            if 0.0 < pred < RESOLVE * abs(U):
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


class StageResult(NamedTuple):
    """Outcome of one solve stage.

    ``reason`` is "converged"; what ``stop(z, U)`` returned when it ended the stage
    (:func:`stop_reason`: "ejected" or "drained"); "max_iter" (the last Newton run took
    ``MAX_ITER`` steps); or "stalled" (the trust region collapsed short of convergence,
    also after the L-BFGS-B fallback)."""

    z: np.ndarray
    converged: bool
    iterations: int
    reason: str


def minimise(fun, z0, lo, hi, box, gtol, stop=None, newton=None) -> StageResult:
    """Newton; if its line search stalls short of convergence, L-BFGS-B then Newton again.

    ``newton(z)`` → (z, converged, iterations) replaces :func:`_newton` (the compiled
    solver of :func:`minimise_grasp`, which must stop where ``stop`` says); ``fun`` then
    serves L-BFGS-B only."""
    if newton is None:
        newton = lambda z_: _newton(fun, z_, lo, hi, box, gtol, stop=stop)  # noqa: E731
    stopped = lambda z_: "" if stop is None else stop(z_, fun(z_, 1)[0])  # noqa: E731
    z, conv, it = newton(z0)
    last = it
    if not conv and it < MAX_ITER and not stopped(z):
        z = _lbfgsb(fun, z, lo, hi, box)
        z, conv, last = newton(z)
        it += last
    reason = "converged" if conv else stopped(z) or ("max_iter" if last >= MAX_ITER else "stalled")
    return StageResult(z, bool(conv), int(it), reason)


def stop_reason(z, U, sc, q0, stop_at, u_floor) -> str:
    """Why a grasp stage ends early: "ejected" when the object (z's first two variables,
    scaled by ``sc``) is ``stop_at`` (m, when > 0) from ``q0``; "drained" when the
    potential U (J) is below ``u_floor``; else "" (go on). The compiled Newton tests the
    same two conditions."""
    if escaped(z, sc, q0, stop_at):
        return "ejected"
    return "drained" if U < u_floor else ""


def minimise_grasp(z0, lo, hi, box, gtol, problem, stop_at=-1.0, u_floor=-np.inf) -> StageResult:
    """:func:`minimise` of the grasp potential in one stage's variables, with the compiled
    Newton (:func:`~handopt.families.fractal.kernels.trust_region.newton_grasp`).
    ``problem`` is (u0, cols, sc, hand, shp) of
    :func:`handopt.families.fractal.kernels.potential.objective`; ``stop_at`` and
    ``u_floor`` as :func:`stop_reason`'s."""
    u0, cols, sc, hand, shp = problem
    fun = lambda z, order: objective(order, z, u0, cols, sc, hand, shp)[:order + 1]  # noqa: E731
    stop = lambda z, U: stop_reason(z, U, sc, u0[:3], stop_at, u_floor)  # noqa: E731
    newton = lambda z: newton_grasp(np.ascontiguousarray(z, dtype=float), lo, hi, box, gtol, MAX_ITER,  # noqa: E731
                                    float(stop_at), float(u_floor), u0, cols, sc, hand, shp)
    return minimise(fun, z0, lo, hi, box, gtol, stop=stop, newton=newton)
