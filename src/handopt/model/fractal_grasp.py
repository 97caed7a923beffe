"""Compliant fingertip contact model and the two-stage Fractal Hand grasp solver.

Model (DESIGN.md §7; paper §VI)
-------------------------------
Generalised coordinates u = (q, Θ) = (x, y, θ_o, θ₁, θ₂, a): the object pose (m, m, rad)
then the hand joint vector (rad…, m).  Tip k overlaps the object by
δ_k = ρ − sdf(R(−θ_o)(c_k − x)), c_k the tip disc centre; in a concave corner of a polygon
a tip touches each wall, with one overlap per wall (:mod:`handopt.objects.contacts`), so
the sum below runs over contacts.  Total potential

    U(u) = Σ_k φ(δ_k) + ½ k_s Σ θ² + F_a·a,
    φ = (2/5) k_c δ^{5/2} ("hertz", f = k_c δ^{3/2})  or  ½ k_c δ² ("linear", f = k_c δ),

for δ > 0 (φ = 0 otherwise).  Its Hessian splits as eq. 17 of the paper,
∇²U = K¹ + K² + k_s I_θ with K¹ = Σ f'(δ) ∇δ∇δᵀ and K² = Σ f(δ) ∇²δ; ∇²δ is exact
(the object's sdf Hessian in closed form, ``object_sdf2``).

Grasp (two stages)
------------------
1. Object fixed at the test pose; from the open hand (a = opening_max, joints 0) the
   actuator closes.  While nothing touches, only F_a·a changes, so the closing is
   fast-forwarded to just before first contact (a scan over a with the joints at 0), then
   U is minimised over (θ₁, θ₂, a) within the joint-limit and opening bounds.
2. a locked; U is minimised over (q, θ₁, θ₂) (for a circle θ_o is a symmetry and is
   held).

Both stages use a projected trust-region Newton method with the exact subproblem solved in
the Hessian's eigenbasis (:mod:`handopt.model.trust_region`). The trust region never lets
a tip move more than 2 mm per step, so no tip can tunnel through the object (whose
potential is a barrier ≫ F_a·opening), and it follows negative curvature, so the result is
a local minimum and not the saddle a symmetric start would otherwise sit on. (With the
default r > ρ each fingertip link is an inverted pendulum — its rotational stiffness is
k_s − f (r − ρ)(1 + (r − ρ)/(ρ + r_O)) — so such saddles are common.) L-BFGS-B turned out
far slower on this stiff, non-convex problem (condition numbers ~1e5), so it is only a
fallback, bounded to a few trust boxes, if the trust region collapses short of
convergence; Newton then polishes again. Near a minimum the decrease a step promises can
fall below the rounding of U (≈ 1e-16·F_a·a); such a step is judged by the projected
gradient instead, so the solve converges rather than stalling. A stage that has not
converged after ``trust_region.MAX_ITER`` steps (the object is still sliding out) is
reported as not converged.

Settled ⇔ both stages converged, ≥ 1 contact kept and translational displacement from the
test pose < ``SETTLE_BOUND``·L (stage 2 stops as soon as that bound is crossed: ejected).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from handopt.hands.fractal import FractalSpec, hand_fk, n_finger_joints, n_tips, reach, tree
from handopt.jit import kernel
from handopt.objects.contacts import object_contacts
from handopt.objects.sdf2 import identity_cache, object_sdf2
from handopt.metrics.stiffness import object_stiffness
from handopt.model.trust_region import minimise

__all__ = ["contact_law", "potential", "GraspResult", "solve_grasp", "SETTLE_BOUND"]

SETTLE_BOUND = 1.0        # settled if |Δ(x, y)| < SETTLE_BOUND · L


def contact_law(spec: FractalSpec, delta):
    """Potential φ (J), force f (N) and stiffness f' (N/m) for overlaps δ (m), elementwise."""
    d = np.maximum(np.asarray(delta, dtype=float), 0.0)
    k = spec.k_c
    if spec.contact == "hertz":
        sq = np.sqrt(d)
        return 0.4 * k * d * d * sq, k * d * sq, 1.5 * k * sq
    return 0.5 * k * d * d, k * d, np.where(d > 0, k, 0.0)


@kernel
def _fk_kernel(Theta, nj, nt, n, dw, dp, r, rho, parent, side):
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
def _assemble(order, q, Theta, P, C, chain, tip, sdf, gobj, Sobj, rho, k_c, hertz, k_s, F_a):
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
        for l in range(n):
            g = chain[kl, l]
            idx[3 + l] = 3 + fi * nj + g
            wx, wy = C[kt, 0] - P[fi, g, 0], C[kt, 1] - P[fi, g, 1]
            A[0, 3 + l], A[1, 3 + l] = -sx * wy, sx * wx   # ∂c/∂θ_g = sx·M(c − P_g)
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


@lru_cache(maxsize=None)
def _tables(n):
    t = tree(n)
    nt = 2 ** (n - 1)
    chain = np.array([np.flatnonzero(t.anc[k]) for k in range(nt)], dtype=np.int64).reshape(nt, n)
    return np.ascontiguousarray(t.parent.astype(np.int64)), np.ascontiguousarray(t.side.astype(np.float64)), chain


@identity_cache
def _hand_arrays(spec):
    parent, side, chain = _tables(spec.n)
    return (n_finger_joints(spec), n_tips(spec), parent, side, chain,
            np.asarray(spec.d_w + (0.0,), dtype=float), np.asarray(spec.d_p + (0.0,), dtype=float))


def potential(spec: FractalSpec, shape, q, Theta, *, order: int = 2) -> dict:
    """Total potential and its derivatives over u = (q, Θ).

    Parameters
    ----------
    q : array_like, shape (3,)
        Object pose (x, y, θ_o), m and rad.
    Theta : array_like, shape (2^{n+1} − 1,)
        Hand joints (θ₁, θ₂, a).
    order : {0, 1, 2}
        0: value only; 1: plus gradient; 2: plus Hessian and its parts K¹, K².

    Returns
    -------
    dict with ``U`` (J); per contact (m of them: one per tip, and one more for every
    further wall a tip touches in a concave corner, see :mod:`handopt.objects.contacts`)
    ``tip`` (m,) its tip, ascending; ``delta`` (m,) overlaps, m; ``force`` (m,) N;
    ``normal`` (m, 2) world outward object normals; ``point`` (m, 2) contact points (object
    boundary), m; ``active`` (m,) bool; for order ≥ 1 ``grad`` (3 + nΘ,); for order 2
    ``hess``, ``K1``, ``K2`` (3 + nΘ, 3 + nΘ), mixed SI units (N/m, N, N·m per rad).
    """
    q = np.ascontiguousarray(q, dtype=float)
    Theta = np.ascontiguousarray(Theta, dtype=float)
    nj, nt, parent, side, chain, dw, dp = _hand_arrays(spec)
    P, C = _fk_kernel(Theta, nj, nt, spec.n, dw, dp, spec.r, spec.rho, parent, side)
    c0, s0 = math.cos(q[2]), math.sin(q[2])
    v = C - q[:2]
    p = np.stack([c0 * v[:, 0] + s0 * v[:, 1], -s0 * v[:, 0] + c0 * v[:, 1]], axis=1)
    tip, sdf, g, S = object_contacts(shape, p, spec.rho, hessian=order >= 2)
    if S is None:
        S = np.zeros((sdf.shape[0], 2, 2))
    U, grad, H, K1, force, normal = _assemble(order, q, Theta, P, C, chain, tip, sdf, g, S, spec.rho,
                                              spec.k_c, spec.contact == "hertz", spec.k_s, spec.F_a)
    delta = spec.rho - sdf
    out = {"U": float(U), "delta": delta, "force": force, "active": delta > 0, "normal": normal,
           "point": C[tip] - sdf[:, None] * normal, "tip": tip}
    if order >= 1:
        out["grad"] = grad
    if order >= 2:
        K2 = H - K1
        K2[np.arange(3, 3 + 2 * nj), np.arange(3, 3 + 2 * nj)] -= spec.k_s
        out.update(hess=H, K1=K1, K2=K2)
    return out


def _first_contact_opening(spec, shape, q, nj):
    """Largest a on a fine scan at which a straight (θ = 0) hand does not yet touch.

    Returns the last contact-free opening before first contact, or None if the straight
    hand never touches for a ∈ [0, opening_max].
    """
    step = 0.5 * spec.rho  # tips move a/2: a quarter tip diameter per scan step cannot skip an object
    grid = np.arange(spec.opening_max, -1e-12, -step)
    base = hand_fk(spec, np.concatenate([np.zeros(2 * nj), [0.0]]))["centres"]
    nt2 = base.shape[0]
    shift = np.where(np.arange(nt2) < nt2 // 2, -0.5, 0.5)
    pts = base[None, :, :] + np.stack([shift[None, :] * grid[:, None], np.zeros((grid.size, nt2))], axis=2)
    v = pts.reshape(-1, 2) - q[:2]
    c0, s0 = math.cos(q[2]), math.sin(q[2])
    p = np.stack([c0 * v[:, 0] + s0 * v[:, 1], -s0 * v[:, 0] + c0 * v[:, 1]], axis=1)
    touch = (spec.rho - object_sdf2(shape, p, hessian=False)[0]).reshape(grid.size, nt2).max(axis=1) > 0
    if not touch.any():
        return None
    i = int(np.argmax(touch))
    return float(grid[max(i - 1, 0)])


@dataclass(frozen=True)
class GraspResult:
    """Outcome of ``solve_grasp`` (arrays are read-only copies; SI units).

    Attributes
    ----------
    q0, q : (3,) test pose and settled pose (x, y, θ_o).
    Theta : (2^{n+1} − 1,) settled hand joints (θ₁, θ₂, a).
    converged : both stages converged.  settled : converged, ≥ 1 contact, small displacement.
    displacement : |Δ(x, y)|, m.  rotation : Δθ_o, rad.
    n_contacts : contacts made (a tip in a concave corner makes one per wall).
    tips : (m,) the tip of each contact (m = 2^n, plus one per further wall touched).
    delta, force : (m,) overlaps (m) and forces (N).
    points, normals : (m, 2) contact points (m) and outward object normals.
    K_q, K1, K2 : (3, 3) object stiffness (Schur complement) and the q-blocks of the
        eq. 17 parts, θ row/column scaled by 1/L (all entries N/m).
    eigenvalues : (3,) of K_q, ascending, N/m.  lambda_min : the stability measure
        (translational block for circles, see ``object_stiffness``).  stable : bool.
    """

    q0: np.ndarray
    q: np.ndarray
    Theta: np.ndarray
    converged: bool
    settled: bool
    displacement: float
    rotation: float
    n_contacts: int
    tips: np.ndarray
    delta: np.ndarray
    force: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    K_q: np.ndarray
    K1: np.ndarray
    K2: np.ndarray
    eigenvalues: np.ndarray
    lambda_min: float
    stable: bool
    iterations: int


def solve_grasp(spec: FractalSpec, shape, pose) -> GraspResult:
    """Close the hand on ``shape`` held at ``pose``, release it, and analyse the result.

    Parameters
    ----------
    pose : array_like, shape (3,)
        Test pose (x, y, θ_o) of the object's centroid, m and rad.
    """
    q0 = np.asarray(pose, dtype=float).copy()
    nj = n_finger_joints(spec)
    nT = 2 * nj + 1
    ell = max(reach(spec), shape.L)           # length scale that makes m- and rad-variables comparable
    lim = spec.theta_lim
    box_len, box_ang = 0.4 * spec.rho / ell, 0.15
    gtol = 1e-9 * spec.F_a * ell
    Theta = np.zeros(nT)
    a_start = _first_contact_opening(spec, shape, q0, nj)
    it_total = 0
    conv1 = False
    if a_start is not None:
        Theta[-1] = a_start
        lo1 = np.concatenate([np.full(2 * nj, -lim), [0.0]])
        hi1 = np.concatenate([np.full(2 * nj, lim), [spec.opening_max / ell]])
        sc1 = np.concatenate([np.ones(2 * nj), [ell]])

        def f1(z, order):
            th = z * sc1
            r = potential(spec, shape, q0, th, order=order)
            g = r["grad"][3:] * sc1
            return (r["U"], g) if order == 1 else (r["U"], g, r["hess"][3:, 3:] * np.outer(sc1, sc1))

        box1 = np.concatenate([np.full(2 * nj, box_ang), [box_len]])
        z, conv1, it = minimise(f1, Theta / sc1, lo1, hi1, box1, gtol)
        Theta = z * sc1
        it_total += it
    # stage 2: lock a, release the object; a circle's rotation is a symmetry and is held
    a_lock = Theta[-1]
    rot_free = shape.symmetry_order != 0
    free_q = [0, 1, 2] if rot_free else [0, 1]
    nq = len(free_q)
    sc2 = np.concatenate([np.full(2, ell), np.ones(nq - 2), np.ones(2 * nj)])
    lo2 = np.concatenate([np.full(nq, -np.inf), np.full(2 * nj, -lim)])
    hi2 = np.concatenate([np.full(nq, np.inf), np.full(2 * nj, lim)])
    cols = np.array(free_q + list(range(3, 3 + 2 * nj)))

    def unpack(z):
        x = z * sc2
        q = q0.copy()
        q[free_q] = x[:nq]
        return q, np.concatenate([x[nq:], [a_lock]])

    def f2(z, order):
        q, th = unpack(z)
        r = potential(spec, shape, q, th, order=order)
        g = r["grad"][cols] * sc2
        return (r["U"], g) if order == 1 else (r["U"], g, r["hess"][np.ix_(cols, cols)] * np.outer(sc2, sc2))

    def escaped(z):
        # beyond the settle bound the pose counts as ejected whatever happens next
        return np.hypot(*(z[:2] * ell - q0[:2])) >= SETTLE_BOUND * shape.L

    box2 = np.concatenate([np.full(2, box_len), np.full(nq - 2, box_ang), np.full(2 * nj, box_ang)])
    z0 = np.concatenate([q0[free_q] / sc2[:nq], Theta[:-1]])
    conv2 = False
    if a_start is not None:
        z, conv2, it = minimise(f2, z0, lo2, hi2, box2, gtol, stop=escaped)
        it_total += it
    else:
        z = z0
    q, Theta = unpack(z)
    r = potential(spec, shape, q, Theta, order=2)
    n_c = int(r["active"].sum())
    disp = float(np.hypot(*(q[:2] - q0[:2])))
    converged = bool(conv1 and conv2)
    settled = converged and n_c >= 1 and disp < SETTLE_BOUND * shape.L
    at_limit = np.abs(Theta[:-1]) >= lim - 1e-9
    st = object_stiffness(r["hess"], r["K1"], r["K2"], locked=np.concatenate([at_limit, [True]]),
                          L=shape.L, rotation_is_symmetry=not rot_free)
    ro = lambda x: np.array(x, dtype=float).copy()
    return GraspResult(q0=ro(q0), q=ro(q), Theta=ro(Theta), converged=converged, settled=settled,
                       displacement=disp, rotation=float(q[2] - q0[2]), n_contacts=n_c,
                       tips=np.array(r["tip"], dtype=np.int64), delta=ro(r["delta"]), force=ro(r["force"]),
                       points=ro(r["point"]),
                       normals=ro(r["normal"]), K_q=st["K_q"], K1=st["K1"], K2=st["K2"],
                       eigenvalues=st["eigenvalues"], lambda_min=st["lambda_min"],
                       stable=bool(settled and st["stable"]), iterations=it_total)
