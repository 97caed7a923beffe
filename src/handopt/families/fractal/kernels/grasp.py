"""One Fractal Hand grasp, compiled from the closing scan to the stiffness verdict.

:func:`grasp_pose` is :func:`handopt.families.fractal.grasp.solve_grasp`'s whole path for
a shape with primitive arrays: the scan to just before first contact, the closing stage
and the release stage (each :func:`~handopt.families.fractal.kernels.trust_region.newton_grasp`
with the inputs the Python stages build), the potential at the end, and the object
stiffness of :mod:`handopt.families.fractal.stiffness`. The same operations in the same
order, so the stages take the same steps and every float of the solve is the same; the
stiffness's eigen-decompositions and products are LAPACK and BLAS calls as scipy's and
numpy's are, through another build, so K_q may differ from the Python path's in its last
bits. At shallow depths the Python around the solve cost more than the solve (three
quarters of a depth-1 grasp); at depth 4 a few per cent.

Where a stage would need the L-BFGS-B fallback (its Newton run stopped short of
convergence, not at ``maxit``, with no stop reason), it returns at once with ``done``
False, and the caller solves that pose the Python way, which takes the same steps up to
there.
"""
from __future__ import annotations

import math

import numpy as np

from handopt.families.fractal.kernels.distance import sdf2_kernel
from handopt.families.fractal.kernels.potential import objective, potential_u
from handopt.families.fractal.kernels.trust_region import escaped, newton_grasp
from handopt.jit import kernel

__all__ = ["grasp_pose", "REASONS", "STABLE_REL_TOL"]

#: Stage outcomes by code: as :class:`handopt.families.fractal.solver.StageResult`'s reason.
REASONS = ("converged", "ejected", "drained", "max_iter")
#: Stable ⇔ λ_min > STABLE_REL_TOL · max|λ| of the scaled K_q (see
#: :mod:`handopt.families.fractal.stiffness`, which takes it from here).
STABLE_REL_TOL = 1e-6


@kernel
def _first_contact(base, grid, q, rho, shp):
    """(touches, a): the largest opening of ``grid`` (descending) before the straight hand,
    whose tip centres at a = 0 are ``base`` (2nt, 2), first touches the object at q."""
    C_, E_, K_, V_, offs, _, _ = shp
    nt2 = base.shape[0]
    c0, s0 = math.cos(q[2]), math.sin(q[2])
    p = np.empty((nt2, 2))
    s = np.empty(nt2)
    g = np.empty((nt2, 2))
    S = np.empty((nt2, 2, 2))
    for i in range(grid.shape[0]):
        for t in range(nt2):
            shift = -0.5 if t < nt2 // 2 else 0.5
            vx = (base[t, 0] + shift * grid[i]) - q[0]
            vy = base[t, 1] - q[1]
            p[t, 0] = c0 * vx + s0 * vy
            p[t, 1] = -s0 * vx + c0 * vy
        sdf2_kernel(p, C_, E_, K_, V_, offs, s, g, S)
        touch = -np.inf
        for t in range(nt2):
            touch = max(touch, rho - s[t])
        if touch > 0.0:
            return True, grid[max(i - 1, 0)]
    return False, 0.0


@kernel
def _stage(z0, lo, hi, box, gtol, maxit, stop_at, u_floor, u0, cols, sc, hand, shp):
    """One stage as :func:`handopt.families.fractal.solver.minimise` runs it without its
    fallback: (z, converged, iterations, reason code, needs the fallback)."""
    z, conv, it = newton_grasp(z0, lo, hi, box, gtol, maxit, stop_at, u_floor, u0, cols, sc, hand, shp)
    if conv:
        return z, True, it, 0, False
    # order 1, typed int64: a literal would compile the potential once more
    one = cols.shape[0] * 0 + 1
    U = objective(one, z, u0, cols, sc, hand, shp)[0]
    if escaped(z, sc, u0[:3], stop_at):
        return z, False, it, 1, False
    if U < u_floor:
        return z, False, it, 2, False
    return z, False, it, 3, it < maxit


@kernel
def _object_stiffness(H, K1, locked, L, rotation_is_symmetry):
    """:func:`handopt.families.fractal.stiffness.object_stiffness`: (K_q, K¹_q, K²_q,
    eigenvalues, λ_min, stable), the 3 × 3 matrices scaled by D = (1, 1, 1/L)."""
    nu = H.shape[0]
    Hs = 0.5 * (H + H.T)
    nf = 0
    for i in range(nu - 3):
        if not locked[i]:
            nf += 1
    free = np.empty(nf, dtype=np.int64)
    f = 0
    for i in range(nu - 3):
        if not locked[i]:
            free[f] = 3 + i
            f += 1
    K = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            K[i, j] = Hs[i, j]
    if nf > 0:
        Hff = np.empty((nf, nf))
        Hkf = np.empty((3, nf))
        for i in range(nf):
            for j in range(nf):
                Hff[i, j] = Hs[free[i], free[j]]
        for i in range(3):
            for j in range(nf):
                Hkf[i, j] = Hs[i, free[j]]
        w, V = np.linalg.eigh(Hff)
        tol = 1e-12 * max(np.max(np.abs(w)), 1e-300)
        X = np.dot(Hkf, V)
        Xi = np.empty((3, nf))
        for j in range(nf):
            inv = 1.0 / w[j] if abs(w[j]) > tol else 0.0
            for i in range(3):
                Xi[i, j] = X[i, j] * inv
        K = K - np.dot(Xi, X.T)
        K = 0.5 * (K + K.T)
    D = np.array([1.0, 1.0, 1.0 / L])
    Kq = np.empty((3, 3))
    K1q = np.empty((3, 3))
    K2q = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            dd = D[i] * D[j]
            Kq[i, j] = K[i, j] * dd
            K1q[i, j] = K1[i, j] * dd
            K2q[i, j] = (H[i, j] - K1[i, j]) * dd
    eig = np.linalg.eigvalsh(Kq)
    lam = np.linalg.eigvalsh(np.ascontiguousarray(Kq[:2, :2]))[0] if rotation_is_symmetry else eig[0]
    scale = np.max(np.abs(eig))
    stable = bool(np.all(np.isfinite(Kq))) and scale > 0.0 and lam > STABLE_REL_TOL * scale
    return Kq, K1q, K2q, eig, lam, stable


@kernel
def grasp_pose(q0, rot_free, hand, shp, base, grid, ell, box_ang, box_len, gtol, theta_lim, opening_max,
               stop_at, half_least, L, maxit):
    """A grasp at test pose q0 (x, y, θ; m, rad), as
    :func:`handopt.families.fractal.grasp.solve_grasp` solves it.

    Parameters
    ----------
    rot_free : bool
        The object's rotation is free (False for a circle: held in stage 2).
    hand, shp : the potential's tuples (:mod:`handopt.families.fractal.potential`).
    base, grid : (2nt, 2) the straight hand's tip centres at a = 0, m; the closing scan's
        openings, descending, m.
    ell, box_ang, box_len, gtol : the solve's length scale (m), trust-region semi-axes
        and gradient tolerance, as ``solve_grasp`` sets them.
    theta_lim, opening_max : joint limit (rad) and the opening's upper bound (m).
    stop_at, half_least : stage 2 ends where the object is ``stop_at`` (m) away, or where
        U − F_a·a falls below ``half_least`` (J).
    L : the object's characteristic length, m.  maxit : Newton steps per stage.

    Returns
    -------
    (done, missed, conv (2,), iterations (2,), reasons (2,) codes of :data:`REASONS`, q (3,),
    Θ, force, normal, tip, sdf per contact, tip centres, K_q, K¹_q, K²_q, eigenvalues,
    λ_min, stable); ``done`` False where a stage needs the fallback (the rest unset).
    """
    nj = hand[0]
    F_a = hand[13]
    nT = 2 * nj + 1
    conv = np.zeros(2, dtype=np.bool_)
    its = np.zeros(2, dtype=np.int64)
    reasons = np.zeros(2, dtype=np.int64)
    Theta = np.zeros(nT)
    q = q0.copy()
    touches, a_start = _first_contact(base, grid, q0, hand[6], shp)
    missed = not touches
    if not missed:
        Theta[nT - 1] = a_start
        lo = np.empty(nT)
        hi = np.empty(nT)
        sc = np.ones(nT)
        box = np.empty(nT)
        for i in range(2 * nj):
            lo[i] = -theta_lim
            hi[i] = theta_lim
            box[i] = box_ang
        lo[nT - 1] = 0.0
        hi[nT - 1] = opening_max / ell
        sc[nT - 1] = ell
        box[nT - 1] = box_len
        u0 = np.concatenate((q0, Theta))
        cols = np.arange(3, 4 + 2 * nj)
        z, c1, it1, r1, fb = _stage(Theta / sc, lo, hi, box, gtol, maxit, -1.0, -np.inf, u0, cols, sc, hand, shp)
        if fb:
            return (False, missed, conv, its, reasons, q, Theta) + _unset()
        conv[0], its[0], reasons[0] = c1, it1, r1
        Theta = z * sc
        # stage 2: the actuator locked, the object released
        nq = 3 if rot_free else 2
        nz = nq + 2 * nj
        sc2 = np.ones(nz)
        lo2 = np.empty(nz)
        hi2 = np.empty(nz)
        box2 = np.empty(nz)
        cols2 = np.empty(nz, dtype=np.int64)
        for i in range(nz):
            lo2[i] = -np.inf if i < nq else -theta_lim
            hi2[i] = np.inf if i < nq else theta_lim
            box2[i] = box_len if i < 2 else box_ang
            cols2[i] = i if i < nq else 3 + (i - nq)
        sc2[0] = ell
        sc2[1] = ell
        z0 = np.empty(nz)
        for i in range(nq):
            z0[i] = q0[i] / sc2[i]
        for i in range(2 * nj):
            z0[nq + i] = Theta[i]
        u2 = np.zeros(3 + nT)
        u2[:3] = q0
        u2[3 + nT - 1] = Theta[nT - 1]
        z, c2, it2, r2, fb = _stage(z0, lo2, hi2, box2, gtol, maxit, stop_at, F_a * Theta[nT - 1] + half_least,
                                    u2, cols2, sc2, hand, shp)
        if fb:
            return (False, missed, conv, its, reasons, q, Theta) + _unset()
        conv[1], its[1], reasons[1] = c2, it2, r2
        x = z * sc2
        for i in range(nq):
            q[i] = x[i]
        for i in range(2 * nj):
            Theta[i] = x[nq + i]
    two = nj * 0 + 2  # order 2, typed int64, as newton_grasp's (one compiled potential)
    U, grad, H, K1, force, normal, tip, sdf, C = potential_u(two, q, Theta, hand, shp)
    locked = np.empty(nT, dtype=np.bool_)
    for i in range(nT - 1):
        locked[i] = abs(Theta[i]) >= theta_lim - 1e-9
    locked[nT - 1] = True
    Kq, K1q, K2q, eig, lam, stable = _object_stiffness(H, K1, locked, L, not rot_free)
    return (True, missed, conv, its, reasons, q, Theta, force, normal, tip, sdf, C, Kq, K1q, K2q, eig, lam, stable)


@kernel(inline="always")
def _unset():
    e3 = np.zeros((3, 3))
    return (np.zeros(1), np.zeros((1, 2)), np.zeros(1, dtype=np.int64), np.zeros(1), np.zeros((1, 2)), e3, e3, e3,
            np.zeros(3), 0.0, False)
