"""Compliant fingertip contact model and the two-stage Fractal Hand grasp solver.

Model (docs/model.md §7; paper §VI)
-------------------------------
Generalised coordinates u = (q, Θ) = (x, y, θ_o, θ₁, θ₂, a): the object pose (m, m, rad)
then the hand joint vector (rad…, m).  Tip k overlaps the object by
δ_k = ρ − sdf(R(−θ_o)(c_k − x)), c_k the tip disc centre; in a concave corner of a polygon
a tip touches each wall, with one overlap per wall (:mod:`handopt.families.fractal.contacts`), so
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
the Hessian's eigenbasis (:mod:`handopt.families.fractal.solver`; its Newton iteration is compiled
together with the potential: :mod:`handopt.families.fractal.kernels.trust_region`,
:mod:`handopt.families.fractal.kernels.potential`). For a shape with primitive arrays the
whole grasp, scan, stages, final potential and stiffness, is one compiled call
(:mod:`handopt.families.fractal.kernels.grasp`, the same steps and floats); the stages
here serve the reference solver, shapes known only by their sdf, and the rare pose whose
stage needs the fallback. The trust region never moves the
object or the actuator more than ``STEP_LENGTH`` (2 mm) nor a joint more than
``STEP_ANGLE`` per step, so no tip can tunnel through the object (whose potential is a
barrier ≫ F_a·opening), and it follows negative curvature, so the result is
a local minimum and not the saddle a symmetric start would otherwise sit on. (Where r > ρ
each fingertip link is an inverted pendulum — its rotational stiffness is
k_s − f (r − ρ)(1 + (r − ρ)/(ρ + r_O)) — so such saddles are common.) L-BFGS-B turned out
far slower on this stiff, non-convex problem (condition numbers ~1e5), so it is only a
fallback, bounded to a few trust boxes, if the trust region collapses short of
convergence; Newton then polishes again. Near a minimum the decrease a step promises can
fall below the rounding of U (≈ 1e-16·F_a·a); such a step is judged by the projected
gradient instead, so the solve converges rather than stalling. A stage that has not
converged after ``solver.MAX_ITER`` steps (the object is still sliding out) is
reported as not converged ("max_iter"). Stage 2 also ends early where its outcome is
decided: the object left the settle bound ("ejected"), or U − F_a·a fell below half the
least contact energy that could carry the preload bound (``_least_contact_energy``,
"drained"; U only falls in stage 2).

Settled ⇔ both stages converged, the translational displacement from the test pose is
< ``SETTLE_BOUND``·L (stage 2 stops as soon as that bound is crossed: ejected), and the
contacts still carry a preload: total normal contact force ≥ ``PRELOAD_SHARE``·F_a. A
grasp that slid away or let its preload drain (the fingers fold open around a locked
actuator until the object is barely touched) holds nothing, so it is not settled.
"""
from __future__ import annotations

import math

import numpy as np

from handopt.families.fractal.contacts import object_contacts
from handopt.families.fractal.design import FractalSpec, hand_fk, n_finger_joints, reach
from handopt.families.fractal.distance import identity_cache, object_sdf2
from handopt.families.fractal.kernels.grasp import REASONS, grasp_pose
from handopt.families.fractal.kernels.potential import assemble_potential, fk_kernel, potential_u
from handopt.families.fractal.potential import hand_arrays, shape_arrays
from handopt.families.fractal.result import GraspResult
from handopt.families.fractal.solver import MAX_ITER, StageResult, minimise, minimise_grasp, stop_reason
from handopt.families.fractal.stiffness import object_stiffness

__all__ = ["contact_law", "potential", "GraspResult", "solve_grasp", "SETTLE_BOUND", "PRELOAD_SHARE",
           "STATUSES", "STEP_LENGTH", "STEP_ANGLE"]

#: Trust-region semi-axes: the most one step moves the object or the actuator (m) and a
#: joint (rad). Fixed rather than tied to ρ: steps of 0.4ρ = 8 mm at ρ = 20 mm let the
#: object jump out of shallow wedged minima that a quasi-static path cannot leave (on the
#: square at depth 3, 2 of 18 test poses settled instead of 4).
STEP_LENGTH, STEP_ANGLE = 0.002, 0.15
SETTLE_BOUND = 1.0        # settled only if |Δ(x, y)| < SETTLE_BOUND · L
PRELOAD_SHARE = 0.1       # settled only if the total normal contact force ≥ PRELOAD_SHARE · F_a
#: Values of :attr:`GraspResult.status`, the outcome of a grasp in one word.
STATUSES = ("settled", "drained", "ejected", "missed", "max_iter", "stalled")


def contact_law(spec: FractalSpec, delta):
    """Potential φ (J), force f (N) and stiffness f' (N/m) for overlaps δ (m), elementwise."""
    d = np.maximum(np.asarray(delta, dtype=float), 0.0)
    k = spec.k_c
    if spec.contact == "hertz":
        sq = np.sqrt(d)
        return 0.4 * k * d * d * sq, k * d * sq, 1.5 * k * sq
    return 0.5 * k * d * d, k * d, np.where(d > 0, k, 0.0)


def potential(spec: FractalSpec, shape, q, Theta, *, order: int = 2, reference: bool = False) -> dict:
    """Total potential and its derivatives over u = (q, Θ).

    Parameters
    ----------
    q : array_like, shape (3,)
        Object pose (x, y, θ_o), m and rad.
    Theta : array_like, shape (2^{n+1} − 1,)
        Hand joints (θ₁, θ₂, a).
    order : {0, 1, 2}
        0: value only; 1: plus gradient; 2: plus Hessian and its parts K¹, K².
    reference : bool
        Compose the kernels from Python (the path of a shape known only by its sdf) rather
        than call the fused one (:func:`handopt.families.fractal.kernels.potential.potential_u`); the
        same floats, for checking it.

    Returns
    -------
    dict with ``U`` (J); per contact (m of them: one per tip, and one more for every
    further wall a tip touches in a concave corner, see :mod:`handopt.families.fractal.contacts`)
    ``tip`` (m,) its tip, ascending; ``delta`` (m,) overlaps, m; ``force`` (m,) N;
    ``normal`` (m, 2) world outward object normals; ``point`` (m, 2) contact points (object
    boundary), m; ``active`` (m,) bool; for order ≥ 1 ``grad`` (3 + nΘ,); for order 2
    ``hess``, ``K1``, ``K2`` (3 + nΘ, 3 + nΘ), mixed SI units (N/m, N, N·m per rad).
    """
    q = np.ascontiguousarray(q, dtype=float)
    Theta = np.ascontiguousarray(Theta, dtype=float)
    hand = hand_arrays(spec)
    shp = shape_arrays(shape)
    if shp is not None and not reference:
        U, grad, H, K1, force, normal, tip, sdf, C = potential_u(order, q, Theta, hand, shp)
    else:  # the same steps composed here (a shape known only by its sdf needs this path)
        P, C = fk_kernel(Theta, *hand[:9])
        chain = hand[9]
        c0, s0 = math.cos(q[2]), math.sin(q[2])
        v = C - q[:2]
        p = np.stack([c0 * v[:, 0] + s0 * v[:, 1], -s0 * v[:, 0] + c0 * v[:, 1]], axis=1)
        tip, sdf, g, S = object_contacts(shape, p, spec.rho, hessian=order >= 2)
        if S is None:
            S = np.zeros((sdf.shape[0], 2, 2))
        U, grad, H, K1, force, normal = assemble_potential(order, q, Theta, P, C, chain, tip, sdf, g, S, spec.rho,
                                                  spec.k_c, spec.contact == "hertz", spec.k_s, spec.F_a)
    delta = spec.rho - sdf
    out = {"U": float(U), "delta": delta, "force": force, "active": delta > 0, "normal": normal,
           "point": C[tip] - sdf[:, None] * normal, "tip": tip}
    if order >= 1:
        out["grad"] = grad
    if order >= 2:
        K2 = H - K1
        nj = hand[0]
        K2[np.arange(3, 3 + 2 * nj), np.arange(3, 3 + 2 * nj)] -= spec.k_s
        out.update(hess=H, K1=K1, K2=K2)
    return out


@identity_cache
def _closing_scan(spec):
    """(openings, tip centres): the closing scan's openings a, descending from opening_max
    (m), and the straight hand's tip centres at a = 0 (2nt, 2)."""
    step = 0.5 * spec.rho  # tips move a/2: a quarter tip diameter per scan step cannot skip an object
    grid = np.arange(spec.opening_max, -1e-12, -step)
    base = hand_fk(spec, np.zeros(2 * n_finger_joints(spec) + 1))["centres"]
    return np.ascontiguousarray(grid), np.ascontiguousarray(base)


def _first_contact_opening(spec, shape, q):
    """Largest a on a fine scan at which a straight (θ = 0) hand does not yet touch.

    Returns the last contact-free opening before first contact, or None if the straight
    hand never touches for a ∈ [0, opening_max].
    """
    grid, base = _closing_scan(spec)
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


def _minimise(spec, shape, shp, stage, z0, lo, hi, box, gtol, reference, stop_at=-1.0, u_floor=-np.inf):
    """One solve stage over u = u0 with u[cols] = z·sc (``stage`` = (u0, cols, sc)): the
    compiled solver, or with ``reference`` (or a shape known only by its sdf) the Python
    one over :func:`potential`, which takes the same steps. ``stop_at`` and ``u_floor``
    end it early (:func:`~handopt.families.fractal.solver.stop_reason`)."""
    u0, cols, sc = stage
    if shp is not None and not reference:
        return minimise_grasp(z0, lo, hi, box, gtol, (u0, cols, sc, hand_arrays(spec), shp), stop_at, u_floor)

    def fun(z, order):
        u = u0.copy()
        u[cols] = z * sc
        r = potential(spec, shape, u[:3], u[3:], order=order, reference=reference)
        g = r["grad"][cols] * sc
        return (r["U"], g) if order == 1 else (r["U"], g, r["hess"][np.ix_(cols, cols)] * np.outer(sc, sc))

    return minimise(fun, z0, lo, hi, box, gtol, stop=lambda z, U: stop_reason(z, U, sc, u0[:3], stop_at, u_floor))


def _close(spec, shape, shp, q0, nj, ell, box_ang, box_len, gtol, reference):
    """Stage 1: the hand closes on the object held at q0. Returns (Θ, StageResult) with Θ
    (2nj + 1,), or (Θ open and straight, None) when the straight hand never touches."""
    Theta = np.zeros(2 * nj + 1)
    a_start = _first_contact_opening(spec, shape, q0)
    if a_start is None:
        return Theta, None
    Theta[-1] = a_start
    lim = spec.theta_lim
    lo = np.concatenate([np.full(2 * nj, -lim), [0.0]])
    hi = np.concatenate([np.full(2 * nj, lim), [spec.opening_max / ell]])
    sc = np.concatenate([np.ones(2 * nj), [ell]])
    box = np.concatenate([np.full(2 * nj, box_ang), [box_len]])
    stage = (np.concatenate([q0, Theta]), np.arange(3, 4 + 2 * nj), sc)
    res = _minimise(spec, shape, shp, stage, Theta / sc, lo, hi, box, gtol, reference)
    return res.z * sc, res


def _release(spec, shape, shp, q0, Theta, free_q, ell, box_ang, box_len, gtol, reference):
    """Stage 2: the actuator locked at Θ[-1], the object released; minimise over the free
    pose coordinates ``free_q`` and the passive joints. Returns (q, Θ, StageResult)."""
    nj = (Theta.size - 1) // 2
    nq = len(free_q)
    lim = spec.theta_lim
    sc = np.concatenate([np.full(2, ell), np.ones(nq - 2), np.ones(2 * nj)])
    lo = np.concatenate([np.full(nq, -np.inf), np.full(2 * nj, -lim)])
    hi = np.concatenate([np.full(nq, np.inf), np.full(2 * nj, lim)])
    cols = np.array(list(free_q) + list(range(3, 3 + 2 * nj)), dtype=np.int64)
    box = np.concatenate([np.full(2, box_len), np.full(nq - 2, box_ang), np.full(2 * nj, box_ang)])
    z0 = np.concatenate([q0[free_q] / sc[:nq], Theta[:-1]])
    # beyond the settle bound the pose counts as ejected, and below the floor as drained,
    # whatever happens next
    stage = (np.concatenate([q0, np.zeros(2 * nj), [Theta[-1]]]), cols, sc)
    res = _minimise(spec, shape, shp, stage, z0, lo, hi, box, gtol, reference, stop_at=SETTLE_BOUND * shape.L,
                    u_floor=spec.F_a * Theta[-1] + 0.5 * _least_contact_energy(spec, shp))
    x = res.z * sc
    q = q0.copy()
    q[free_q] = x[:nq]
    return q, np.concatenate([x[nq:], [Theta[-1]]]), res


def _least_contact_energy(spec, shp) -> float:
    """The least contact energy (J) of any state whose contacts carry the preload bound.

    Σ φ(f_k) subject to Σ f_k = P = PRELOAD_SHARE·F_a, φ convex in f (Hertz
    φ = (2/5) k_c^{−2/3} f^{5/3}, linear φ = f²/(2 k_c)), is least with P shared equally
    by as many contacts as there can be: one per tip, and for a concave polygon up to one
    per edge and vertex of it. Stage 2 only ever lowers U = Σ φ + ½ k_s Σ θ² + F_a·a, so
    once U − F_a·a falls below this, the grasp can no longer end with that preload (the
    caller's floor is half of it: steps judged by the gradient may raise U by rounding).
    ``shp`` is :func:`~handopt.families.fractal.potential.shape_arrays`' tuple or None.
    """
    m = 2 ** spec.n
    if shp is not None and shp[6]:
        m *= 2 * shp[5].shape[0]
    f = PRELOAD_SHARE * spec.F_a / m
    per = 0.4 * f ** (5.0 / 3.0) * spec.k_c ** (-2.0 / 3.0) if spec.contact == "hertz" else f * f / (2 * spec.k_c)
    return m * per


def _status(stages, displacement, bound, n_contacts, preload, F_a) -> str:
    """The grasp's outcome in one word (see :class:`GraspResult`)."""
    if stages[0] is None:
        return "missed"
    for st in stages:
        if st.reason == "ejected" or displacement >= bound:
            return "ejected"
        if not st.converged:
            return st.reason
    return "settled" if n_contacts >= 1 and preload >= PRELOAD_SHARE * F_a else "drained"


def solve_grasp(spec: FractalSpec, shape, pose, *, reference: bool = False) -> GraspResult:
    """Close the hand on ``shape`` held at ``pose``, release it, and analyse the result.

    Parameters
    ----------
    pose : array_like, shape (3,)
        Test pose (x, y, θ_o) of the object's centroid, m and rad.
    reference : bool
        Solve with the Python trust-region solver instead of the compiled one (the same
        method and steps; for checking the compiled one).
    """
    q0 = np.asarray(pose, dtype=float).copy()
    nj = n_finger_joints(spec)
    ell = max(reach(spec), shape.L)           # length scale that makes m- and rad-variables comparable
    box_len, box_ang = STEP_LENGTH / ell, STEP_ANGLE
    gtol = 1e-9 * spec.F_a * ell
    shp = shape_arrays(shape)
    # a circle's rotation is a symmetry and is held
    rot_free = shape.symmetry_order != 0
    if shp is not None and not reference:
        done = _solve_compiled(spec, shape, shp, q0, rot_free, ell, box_ang, box_len, gtol)
        if done is not None:
            return done
    scales = (ell, box_ang, box_len, gtol, reference)
    Theta, st1 = _close(spec, shape, shp, q0, nj, *scales)
    free_q = [0, 1, 2] if rot_free else [0, 1]
    st2 = None
    q = q0.copy()
    if st1 is not None:
        q, Theta, st2 = _release(spec, shape, shp, q0, Theta, free_q, *scales)
    r = potential(spec, shape, q, Theta, order=2)
    at_limit = np.abs(Theta[:-1]) >= spec.theta_lim - 1e-9
    st = object_stiffness(r["hess"], r["K1"], r["K2"], locked=np.concatenate([at_limit, [True]]),
                          L=shape.L, rotation_is_symmetry=not rot_free)
    ro = lambda x: np.array(x, dtype=float).copy()  # noqa: E731
    return _grasp_result(spec, shape, q0, ro(q), ro(Theta), (st1, st2), np.array(r["tip"], dtype=np.int64),
                         ro(r["delta"]), ro(r["force"]), ro(r["point"]), ro(r["normal"]), st)


def _solve_compiled(spec, shape, shp, q0, rot_free, ell, box_ang, box_len, gtol):
    """:func:`solve_grasp` in one compiled call
    (:func:`handopt.families.fractal.kernels.grasp.grasp_pose`: the same stages and steps),
    or None where a stage needs the L-BFGS-B fallback (the caller then takes the Python
    path, whose steps are the same up to there)."""
    grid, base = _closing_scan(spec)
    (done, missed, conv, its, reasons, q, Theta, force, normal, tip, sdf, C, Kq, K1q, K2q, eig, lam,
     stable) = grasp_pose(q0, rot_free, hand_arrays(spec), shp, base, grid, ell, box_ang, box_len, gtol,
                          float(spec.theta_lim), float(spec.opening_max), SETTLE_BOUND * shape.L,
                          0.5 * _least_contact_energy(spec, shp), float(shape.L), MAX_ITER)
    if not done:
        return None
    stages = (None, None) if missed else tuple(StageResult(None, bool(conv[i]), int(its[i]), REASONS[reasons[i]])
                                               for i in range(2))
    st = {"K_q": Kq, "K1": K1q, "K2": K2q, "eigenvalues": eig, "lambda_min": float(lam), "stable": bool(stable)}
    return _grasp_result(spec, shape, q0, q, Theta, stages, tip, spec.rho - sdf, force, C[tip] - sdf[:, None] * normal,
                         normal, st)


def _grasp_result(spec, shape, q0, q, Theta, stages, tips, delta, force, points, normals, st) -> GraspResult:
    """The :class:`GraspResult` of a solved grasp: its status and the counts and sums
    that decide it, from the end state (arrays the result may keep), the two stages'
    :class:`~handopt.families.fractal.solver.StageResult` (None, None when missed) and the
    stiffness dict of :func:`~handopt.families.fractal.stiffness.object_stiffness`."""
    n_c = int((delta > 0).sum())
    preload = float(force.sum())
    disp = float(np.hypot(*(q[:2] - q0[:2])))
    status = _status(stages, disp, SETTLE_BOUND * shape.L, n_c, preload, spec.F_a)
    return GraspResult(q0=np.array(q0, dtype=float), q=q, Theta=Theta,
                       converged=all(s is not None and s.converged for s in stages),
                       settled=status == "settled", status=status, preload=preload,
                       displacement=disp, rotation=float(q[2] - q0[2]), n_contacts=n_c,
                       tips=tips, delta=delta, force=force, points=points, normals=normals,
                       K_q=st["K_q"], K1=st["K1"], K2=st["K2"], eigenvalues=st["eigenvalues"],
                       lambda_min=st["lambda_min"], stable=bool(status == "settled" and st["stable"]),
                       iterations=sum(s.iterations for s in stages if s is not None))
