"""The Fractal Hand potential in one compiled pass: kinematics, contacts, derivatives.

:func:`potential_u` gives the total potential U(u) of docs/model.md §7 and its derivatives
over u = (q, Θ) (see :mod:`handopt.families.fractal.grasp` for the model), composing the hand
kinematics, the object's signed distance with its gradient and Hessian
(:mod:`handopt.families.fractal.kernels.distance`), the corner contacts of a concave polygon
(:mod:`handopt.families.fractal.kernels.contacts`) and the assembly of U, ∇U and ∇²U. A grasp solve
evaluates it thousands of times on a 30-odd-variable problem, where composing the same
kernels from Python cost more than the arithmetic; :func:`objective` is the form the
compiled trust-region solver (:func:`handopt.families.fractal.kernels.trust_region.newton_grasp`) calls.

The hand and shape arguments are tuples of arrays, built once per spec and per shape
(:func:`handopt.families.fractal.potential.hand_arrays`,
:func:`handopt.families.fractal.potential.shape_arrays`).
"""
from __future__ import annotations

import math

import numpy as np

from handopt.families.fractal.kernels.contacts import contacts_kernel
from handopt.families.fractal.kernels.distance import sdf2_kernel
from handopt.jit import kernel

__all__ = ["potential_u", "objective"]


@kernel
def fk_kernel(Theta, nj, nt, n, dw, dp, r, rho, parent, side):
    """World joint positions (2, nj, 2) and tip centres (2nt, 2) of both fingers."""
    a = Theta[-1]
    P = np.zeros((2, nj, 2))
    C = np.zeros((2 * nt, 2))
    phi = np.zeros(nj)
    for f in range(2):
        sx = 1.0 if f == 0 else -1.0
        bx = -0.5 * a if f == 0 else 0.5 * a
        th = Theta[f * nj:(f + 1) * nj]
        px = np.zeros(nj)
        py = np.zeros(nj)
        phi[0] = th[0]
        for g in range(1, nj):
            pa = parent[g]
            lv = 0
            m = g + 1
            while m > 1:  # level of joint g (1-based) minus 1 = level of its parent link
                m //= 2
                lv += 1
            ox, oy = dp[lv - 1], side[g] * 0.5 * dw[lv - 1]
            c, s = math.cos(phi[pa]), math.sin(phi[pa])
            px[g] = px[pa] + c * ox - s * oy
            py[g] = py[pa] + s * ox + c * oy
            phi[g] = phi[pa] + th[g]
        for g in range(nj):
            P[f, g, 0] = sx * px[g] + bx
            P[f, g, 1] = py[g]
        for k in range(nt):
            g = nj - nt + k
            C[f * nt + k, 0] = sx * (px[g] + (r - rho) * math.cos(phi[g])) + bx
            C[f * nt + k, 1] = py[g] + (r - rho) * math.sin(phi[g])
    return P, C


@kernel
def assemble_potential(order, q, Theta, P, C, chain, tip, sdf, gobj, Sobj, rho, k_c, hertz, k_s, F_a):
    """Potential, gradient, Hessian and K¹ over u = (q, Θ) (see ``potential``)."""
    nT = Theta.shape[0]
    nj = (nT - 1) // 2
    nt2, n = chain.shape[0] * 2, chain.shape[1]
    nt = nt2 // 2
    nu = 3 + nT
    c0, s0 = math.cos(q[2]), math.sin(q[2])
    U = F_a * Theta[-1]
    for j in range(2 * nj):
        U += 0.5 * k_s * Theta[j] * Theta[j]
    grad = np.zeros(nu)
    H = np.zeros((nu, nu))
    K1 = np.zeros((nu, nu))
    nc = tip.shape[0]
    force = np.zeros(nc)
    normal = np.zeros((nc, 2))
    m = n + 4
    idx = np.zeros(m, np.int64)
    A = np.zeros((2, m))
    Dl = np.zeros(m)
    Hs = np.zeros((m, m))
    for k in range(nc):  # contact k, on tip kt
        kt = tip[k]
        gx, gy = gobj[k, 0], gobj[k, 1]
        nx, ny = c0 * gx - s0 * gy, s0 * gx + c0 * gy
        normal[k, 0], normal[k, 1] = nx, ny
        d = rho - sdf[k]
        if d <= 0.0:
            continue
        if hertz:
            sq = math.sqrt(d)
            U += 0.4 * k_c * d * d * sq
            f, fp = k_c * d * sq, 1.5 * k_c * sq
        else:
            U += 0.5 * k_c * d * d
            f, fp = k_c * d, k_c
        force[k] = f
        if order == 0:
            continue
        fi, kl = kt // nt, kt % nt
        sx = 1.0 if fi == 0 else -1.0
        vx, vy = C[kt, 0] - q[0], C[kt, 1] - q[1]
        # local coordinates: x, y, θ_o, the tip's n chain joints, a
        idx[0], idx[1], idx[2] = 0, 1, 2
        A[:, :] = 0.0
        A[0, 0] = -1.0
        A[1, 1] = -1.0
        for lv in range(n):
            g = chain[kl, lv]
            idx[3 + lv] = 3 + fi * nj + g
            wx, wy = C[kt, 0] - P[fi, g, 0], C[kt, 1] - P[fi, g, 1]
            A[0, 3 + lv], A[1, 3 + lv] = -sx * wy, sx * wx   # ∂c/∂θ_g = sx·M(c − P_g)
        idx[m - 1] = 3 + nT - 1
        A[0, m - 1] = -0.5 * sx                          # ∂c/∂a
        for i in range(m):
            Dl[i] = -(A[0, i] * nx + A[1, i] * ny)
        Dl[2] = vx * ny - vy * nx
        for i in range(m):
            grad[idx[i]] += f * Dl[i]
        if order == 1:
            continue
        # world sdf Hessian S = R S_o Rᵀ
        a00, a01, a11 = Sobj[k, 0, 0], 0.5 * (Sobj[k, 0, 1] + Sobj[k, 1, 0]), Sobj[k, 1, 1]
        S00 = c0 * c0 * a00 - 2 * c0 * s0 * a01 + s0 * s0 * a11
        S11 = s0 * s0 * a00 + 2 * c0 * s0 * a01 + c0 * c0 * a11
        S01 = c0 * s0 * (a00 - a11) + (c0 * c0 - s0 * s0) * a01
        mvx, mvy = -vy, vx
        bx = -ny - (S00 * mvx + S01 * mvy)               # b = M n − S M v
        by = nx - (S01 * mvx + S11 * mvy)
        stt = -(nx * vx + ny * vy) + mvx * (S00 * mvx + S01 * mvy) + mvy * (S01 * mvx + S11 * mvy)
        for i in range(m):
            sa0 = S00 * A[0, i] + S01 * A[1, i]
            sa1 = S01 * A[0, i] + S11 * A[1, i]
            for j in range(i, m):
                Hs[i, j] = sa0 * A[0, j] + sa1 * A[1, j]
        for j in range(m):
            bA = bx * A[0, j] + by * A[1, j]
            if j >= 2:
                Hs[2, j] += bA
            else:
                Hs[j, 2] += bA
        Hs[2, 2] += stt
        # ∂²c/∂θ_g∂θ_h = −(c − P_{deeper}) on the chain (deeper = larger level l)
        for l1 in range(n):
            for l2 in range(l1, n):
                g = chain[kl, l2]
                Hs[3 + l1, 3 + l2] -= nx * (C[kt, 0] - P[fi, g, 0]) + ny * (C[kt, 1] - P[fi, g, 1])
        for i in range(m):
            for j in range(i, m):
                k1 = fp * Dl[i] * Dl[j]
                h = k1 - f * Hs[i, j]
                H[idx[i], idx[j]] += h
                K1[idx[i], idx[j]] += k1
                if i != j:
                    H[idx[j], idx[i]] += h
                    K1[idx[j], idx[i]] += k1
    if order >= 1:
        for j in range(2 * nj):
            grad[3 + j] += k_s * Theta[j]
        grad[nu - 1] += F_a
    if order >= 2:
        for j in range(2 * nj):
            H[3 + j, 3 + j] += k_s
    return U, grad, H, K1, force, normal


@kernel
def potential_u(order, q, Theta, hand, shp):
    """U (J), ∇U (3 + nΘ,), ∇²U and K¹ (3 + nΘ, 3 + nΘ), and per contact its force (m,),
    world normal (m, 2), tip (m,) and boundary distance (m,), with the tip centres
    (2nt, 2); ``order`` as :func:`handopt.families.fractal.grasp.potential`'s."""
    nj, nt, n, dw, dp, r, rho, parent, side, chain, k_c, hertz, k_s, F_a = hand
    C_, E_, K_, V_, offs, Vc, concave = shp
    P, C = fk_kernel(Theta, nj, nt, n, dw, dp, r, rho, parent, side)
    c0, s0 = math.cos(q[2]), math.sin(q[2])
    m = C.shape[0]
    p = np.empty((m, 2))
    for i in range(m):
        vx, vy = C[i, 0] - q[0], C[i, 1] - q[1]
        p[i, 0] = c0 * vx + s0 * vy
        p[i, 1] = -s0 * vx + c0 * vy
    s = np.empty(m)
    g = np.empty((m, 2))
    S = np.empty((m, 2, 2))
    sdf2_kernel(p, C_, E_, K_, V_, offs, s, g, S)
    if concave:
        tip, s, g, S = contacts_kernel(Vc, p, rho, s, g, S)
    else:
        tip = np.arange(m)
    U, grad, H, K1, force, normal = assemble_potential(order, q, Theta, P, C, chain, tip, s, g, S, rho, k_c, hertz,
                                              k_s, F_a)
    return U, grad, H, K1, force, normal, tip, s, C


@kernel
def objective(order, z, u0, cols, sc, hand, shp):
    """U and its gradient (and Hessian for order 2; else an unset array) in the scaled
    variables z of a solve stage: u = u0 with u[cols] = z·sc."""
    u = u0.copy()
    nz = z.shape[0]
    for i in range(nz):
        u[cols[i]] = z[i] * sc[i]
    U, grad, H, _, _, _, _, _, _ = potential_u(order, u[:3], u[3:], hand, shp)
    g = np.empty(nz)
    for i in range(nz):
        g[i] = grad[cols[i]] * sc[i]
    Hz = np.empty((nz, nz))
    if order >= 2:
        for i in range(nz):
            for j in range(nz):
                Hz[i, j] = H[cols[i], cols[j]] * (sc[i] * sc[j])
    return U, g, Hz
