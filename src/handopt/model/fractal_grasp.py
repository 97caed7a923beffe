"""Compliant fingertip contact model and the two-stage Fractal Hand grasp solver.

Model (DESIGN.md §7; paper §VI)
-------------------------------
Generalised coordinates u = (q, Θ) = (x, y, θ_o, θ₁, θ₂, a): the object pose (m, m, rad)
then the hand joint vector (rad…, m).  Tip k overlaps the object by
δ_k = ρ − sdf(R(−θ_o)(c_k − x)), c_k the tip disc centre.  Total potential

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

Both stages use a projected Newton method with a per-iteration trust box (tips move at
most a few mm per step, so a tip can never tunnel through the object, whose potential is
a barrier ≫ F_a·opening) and a backtracking Armijo search; Hessian eigenvalues are
replaced by their absolute values (floored) so every step descends.  If Newton stalls
the result is polished by scipy's L-BFGS-B with the same bounds and re-polished by
Newton.  Settled ⇔ converged, ≥ 1 contact kept and translational displacement from the
test pose < ``SETTLE_BOUND``·L.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.optimize import minimize

from handopt.hands.fractal import FractalSpec, hand_fk, n_finger_joints, n_tips, object_sdf2, reach, tree
from handopt.metrics.stiffness import object_stiffness

__all__ = ["contact_law", "potential", "GraspResult", "solve_grasp", "SETTLE_BOUND"]

SETTLE_BOUND = 1.0        # settled if |Δ(x, y)| < SETTLE_BOUND · L
_MAX_ITER = 300
_NEG_CURV = 1e-7          # relative curvature below which a stationary point is a saddle


def contact_law(spec: FractalSpec, delta):
    """Potential φ (J), force f (N) and stiffness f' (N/m) for overlaps δ (m), elementwise."""
    d = np.maximum(np.asarray(delta, dtype=float), 0.0)
    k = spec.k_c
    if spec.contact == "hertz":
        sq = np.sqrt(d)
        return 0.4 * k * d * d * sq, k * d * sq, 1.5 * k * sq
    return 0.5 * k * d * d, k * d, np.where(d > 0, k, 0.0)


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
    dict with ``U`` (J); ``delta`` (2^n,) overlaps, m; ``force`` (2^n,) N; ``normal``
    (2^n, 2); ``point`` (2^n, 2) contact points, m; ``active`` (2^n,) bool; and for
    order ≥ 1 ``grad`` (3 + nΘ,), for order 2 ``hess``, ``K1``, ``K2`` (3 + nΘ, 3 + nΘ)
    in mixed SI units (N/m, N, N·m per rad pairings).
    """
    q = np.asarray(q, dtype=float)
    Theta = np.asarray(Theta, dtype=float)
    fk = hand_fk(spec, Theta)
    nj, nt = n_finger_joints(spec), n_tips(spec)
    nT = Theta.shape[0]
    nu = 3 + nT
    c0, s0 = math.cos(q[2]), math.sin(q[2])
    v = fk["centres"] - q[:2]
    p = np.stack([c0 * v[:, 0] + s0 * v[:, 1], -s0 * v[:, 0] + c0 * v[:, 1]], axis=1)
    sdf, gn, S_all = object_sdf2(shape, p, hessian=order >= 2)
    delta = spec.rho - sdf
    active = delta > 0
    phi, f, fp = contact_law(spec, delta)
    theta = Theta[:-1]
    U = float(phi.sum() + 0.5 * spec.k_s * theta @ theta + spec.F_a * Theta[-1])
    out = {"U": U, "delta": delta, "force": np.where(active, f, 0.0), "active": active}
    idx = np.flatnonzero(active)
    nw = np.stack([c0 * gn[:, 0] - s0 * gn[:, 1], s0 * gn[:, 0] + c0 * gn[:, 1]], axis=1)
    out["normal"] = nw
    out["point"] = fk["centres"] - sdf[:, None] * nw
    if order == 0:
        return out
    # ∇δ over u for the touching tips: q part (n, v×n), Θ part −nᵀ ∂c/∂Θ
    m = idx.size
    n_a, v_a, dc = nw[idx], v[idx], fk["dc"][idx]
    D = np.zeros((m, nu))
    D[:, 0:2] = n_a
    D[:, 2] = v_a[:, 0] * n_a[:, 1] - v_a[:, 1] * n_a[:, 0]
    D[:, 3:] = -np.einsum("ki,kij->kj", n_a, dc)
    grad = f[idx] @ D
    grad[3:3 + 2 * nj] += spec.k_s * theta
    grad[-1] += spec.F_a
    out["grad"] = grad
    if order == 1:
        return out
    # ∇²σ (σ = sdf in world offset v and θ_o) = Aᵀ S A + e_θ bᵀA + Aᵀ b e_θᵀ + σ_θθ e_θ e_θᵀ + Σ n·∂²c
    S_o = S_all[idx]
    R = np.array([[c0, -s0], [s0, c0]])
    S = np.einsum("ij,kjl,ml->kim", R, S_o, R)
    A = np.zeros((m, 2, nu))
    A[:, 0, 0] = A[:, 1, 1] = -1.0
    A[:, :, 3:] = dc
    Mv = np.stack([-v_a[:, 1], v_a[:, 0]], axis=1)
    Mn = np.stack([-n_a[:, 1], n_a[:, 0]], axis=1)
    b = Mn - np.einsum("kij,kj->ki", S, Mv)
    s_tt = -np.einsum("ki,ki->k", n_a, v_a) + np.einsum("ki,kij,kj->k", Mv, S, Mv)
    SA = np.einsum("kij,kjl->kil", S, A)
    Hs = np.einsum("kil,kim->klm", A, SA)
    bA = np.einsum("ki,kil->kl", b, A)
    Hs[:, 2, :] += bA
    Hs[:, :, 2] += bA
    Hs[:, 2, 2] += s_tt
    # kinematic second derivatives: ∂²c/∂θ_g∂θ_h = −(c − P_{max(g,h)}) on the tip's own chain
    tr = tree(spec.n)
    for f_i in range(2):
        sel = (idx >= f_i * nt) & (idx < (f_i + 1) * nt)
        if not sel.any():
            continue
        k_loc = idx[sel] - f_i * nt
        w = np.einsum("ki,kji->kj", n_a[sel], v_a[sel][:, None, :] + q[:2] - fk["joints"][f_i][None])
        ancm = tr.anc[k_loc]
        blk = -w[:, tr.deeper] * (ancm[:, :, None] & ancm[:, None, :])
        o = 3 + f_i * nj
        Hs[np.flatnonzero(sel)[:, None, None], np.arange(o, o + nj)[None, :, None],
           np.arange(o, o + nj)[None, None, :]] += blk
    K1 = np.einsum("k,ki,kj->ij", fp[idx], D, D)
    K2 = -np.einsum("k,kij->ij", f[idx], Hs)
    H = K1 + K2
    H[np.arange(3, 3 + 2 * nj), np.arange(3, 3 + 2 * nj)] += spec.k_s
    out.update(hess=H, K1=K1, K2=K2)
    return out


@njit(cache=True)
def _eigh(A):
    # compiled LAPACK call: numpy's threaded BLAS costs ~5 ms per small eigh on a loaded host
    return np.linalg.eigh(A)


def _newton(fun, z0, lo, hi, box, gtol, maxit=_MAX_ITER, stop=None):
    """Projected second-order Newton with a trust box, in scaled variables z.

    ``fun(z, order)`` returns (U,) for order 0, (U, g) for 1 and (U, g, H) for 2.  Steps
    use |eigenvalues| of the free-variable Hessian (so they descend through saddles) and
    are cut to the trust box ``box``; at a stationary point a negative-curvature direction
    (λ < −NEG_CURV·max|λ|) is followed, so the result is a local minimum, never a saddle
    (a symmetric start would otherwise stay on the symmetric saddle).  Returns
    (z, converged, iterations); ``stop(z)`` may end the run early.
    """
    z = np.clip(np.asarray(z0, dtype=float), lo, hi)
    for it in range(maxit):
        if stop is not None and stop(z):
            return z, False, it
        U, g, H = fun(z, 2)
        fixed = ((z <= lo + 1e-12) & (g > 0)) | ((z >= hi - 1e-12) & (g < 0))
        fr = np.flatnonzero(~fixed)
        gf = g[fr]
        w, V = _eigh(np.ascontiguousarray(H[np.ix_(fr, fr)]))
        wmax = max(float(np.max(np.abs(w))), 1e-30)
        d = np.zeros_like(z)
        if np.max(np.abs(gf)) <= gtol:
            if w[0] >= -_NEG_CURV * wmax:
                return z, True, it
            v = V[:, 0] if gf @ V[:, 0] <= 0 else -V[:, 0]
            d[fr] = v
            min_decrease = 1e-3 * abs(w[0])  # of the model decrease ½|λ|t², checked below
        else:
            wa = np.maximum(np.abs(w), 1e-9 * wmax + 1e-14)
            d[fr] = -V @ ((V.T @ gf) / wa)
            min_decrease = None
        t = min(1.0, float(np.min(box[fr] / np.maximum(np.abs(d[fr]), 1e-300)))) if min_decrease is None \
            else float(np.min(box[fr] / np.maximum(np.abs(d[fr]), 1e-300)))
        ok = False
        for _ in range(40):
            zn = np.clip(z + t * d, lo, hi)
            dz = zn - z
            Un = fun(zn, 0)[0]
            if min_decrease is None:
                ok = Un <= U + 1e-4 * (g @ dz)
            else:
                ok = Un < U - 0.5 * min_decrease * t * t
            if ok or np.max(np.abs(dz)) < 1e-14:
                break
            t *= 0.5
        if not ok:
            return z, bool(np.max(np.abs(gf)) <= 100 * gtol), it
        z = zn
    U, g, _ = fun(z, 1) + (None,)
    fixed = ((z <= lo + 1e-12) & (g > 0)) | ((z >= hi - 1e-12) & (g < 0))
    return z, bool(np.max(np.abs(np.where(fixed, 0.0, g))) <= gtol), maxit


def _lbfgsb(fun, z0, lo, hi):
    res = minimize(lambda z: fun(z, 1)[:2], z0, jac=True, method="L-BFGS-B",
                   bounds=list(zip(lo, hi)), options={"maxiter": 2000, "ftol": 1e-15, "gtol": 1e-12})
    return np.clip(res.x, lo, hi)


def _minimise(fun, z0, lo, hi, box, gtol, stop=None):
    z, conv, it = _newton(fun, z0, lo, hi, box, gtol, stop=stop)
    if not conv and not (stop is not None and stop(z)):
        z = _lbfgsb(fun, z, lo, hi)
        z, conv, it2 = _newton(fun, z, lo, hi, box, gtol, stop=stop)
        it += it2
    return z, conv, it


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
    n_contacts : touching tips.  delta, force : (2^n,) overlaps (m) and forces (N).
    points, normals : (2^n, 2) contact points (m) and outward object normals.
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
            if order == 0:
                return (r["U"],)
            g = r["grad"][3:] * sc1
            return (r["U"], g) if order == 1 else (r["U"], g, r["hess"][3:, 3:] * np.outer(sc1, sc1))

        box1 = np.concatenate([np.full(2 * nj, box_ang), [box_len]])
        z, conv1, it = _minimise(f1, Theta / sc1, lo1, hi1, box1, gtol)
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
        if order == 0:
            return (r["U"],)
        g = r["grad"][cols] * sc2
        return (r["U"], g) if order == 1 else (r["U"], g, r["hess"][np.ix_(cols, cols)] * np.outer(sc2, sc2))

    def escaped(z):
        return np.hypot(*(z[:2] * ell)) > 2.0 * shape.L

    box2 = np.concatenate([np.full(2, box_len), np.full(nq - 2, box_ang), np.full(2 * nj, box_ang)])
    z0 = np.concatenate([q0[free_q] / sc2[:nq], Theta[:-1]])
    conv2 = False
    if a_start is not None:
        z, conv2, it = _minimise(f2, z0, lo2, hi2, box2, gtol, stop=escaped)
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
                       delta=ro(r["delta"]), force=ro(r["force"]), points=ro(r["point"]),
                       normals=ro(r["normal"]), K_q=st["K_q"], K1=st["K1"], K2=st["K2"],
                       eigenvalues=st["eigenvalues"], lambda_min=st["lambda_min"],
                       stable=bool(settled and st["stable"]), iterations=it_total)
