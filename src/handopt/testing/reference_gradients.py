"""Reference per-finger gradients and wrench sets of serial revision 2 (docs/model.md §4, §6).

The independent oracle for the fast kernels' analytic gradients: where a finger settles on
a boundary point b (the crossing on the edge from node i along joint axis a), the
envelope theorem gives ∂E_f/∂q = w_a · sign(b − c_a) · ∂b/∂q with
∂b/∂q = −(∂g/∂q)/(∂g/∂θ_a), g the signed clearance of the moving links (distance from
their core segments to the object minus r_link). Here both partial derivatives of g are
central differences of :class:`~handopt.testing.reference.ReferenceGeometry` distances at
the settled configuration; no analytic witness or contact normal is used. A free node
settles with zero gradient. The wrench set at a pose is the explicit set of all pair sums
of the two fingers' per-node wrenches, and its radius comes from qhull and a plain loop
over its facets.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from handopt.config import Constants, Resolution
from handopt.families.serial.design import SerialDesign
from handopt.testing.reference_model import ReferenceGeometry, _Finger, _fk, _mirror_shape, finger_pose, to_object

__all__ = ["AGREE", "STEP", "STILL", "clearance", "finger_wrenches", "node_gradients", "pose_wrench_sets",
           "reference_finger_gradients", "reference_minkowski_radius"]

#: First central-difference step of the clearance derivatives (m for x, y and P joints,
#: rad for θ and R joints). A clearance's curvature radius is ρ ≥ r_link = 5 mm (around a
#: witness vertex its level sets are circles of radius r_link), so the truncation error
#: is ≤ (h/ρ)²/6 ≈ 7e-9 of a unit derivative at 1e-6, falling with h²; rounding in the
#: distances (≈ 2e-17 m at 0.1 m coordinates) adds ≈ 2e-17/h, 2e-11 at 1e-6 but 2e-9 at
#: 1e-8. :func:`_derivative` halves the step while the truncation shows.
STEP = 1e-6
#: Successive central differences at h and h/2 differ by ¾ of the first one's truncation
#: error; they must agree to this (m/m or m/rad) for the second to be taken. It also
#: catches a witness that changes feature inside the stencil (an edge's interior to its
#: vertex: g is C¹ there, not C², and the difference is off by up to h/(4ρ) ≈ 5e-5).
#: Measured on 360 boundary points of T3, T7 and T9 against a five-point stencil at
#: 1e-5: at most 1e-9 relative (starting at 1e-7 instead: 3e-8, rounding).
AGREE = 1e-9
#: At most this many halvings (1e-6 → 1.6e-8): a true kink (two witnesses tie) never agrees.
HALVINGS = 6
#: m/rad or m/m: a clearance derivative along the edge's joint at most this is taken as 0,
#: a crossing the joint does not move, whose wrench the model sets to 0 (the fast kernel
#: tests its closed form for exactly 0). A link that moves into contact changes its
#: clearance by about its lever arm (≥ r_link) per radian, or a metre per metre; the
#: differences of one that does not change are rounding, ≈ 1e-17 m / h ≤ 1e-9 at h ≥ 1.6e-8.
STILL = 1e-9


def clearance(fing: _Finger, geom: ReferenceGeometry, pose, config, first_link: int) -> float:
    """g: the least distance from the core segments of links ``first_link``… to the object
    at finger-frame ``pose``, minus r_link (m; > 0 clear, 0 touching)."""
    to_obj = to_object(pose)
    segs = _fk(fing.design, config)[first_link:]
    return min(geom.distance(to_obj(a), to_obj(b)) for a, b in segs) - fing.c.r_link


def _derivative(f) -> float:
    """f'(0) by central differences, the step halved until two estimates agree to
    :data:`AGREE` (at most :data:`HALVINGS` times)."""
    h = STEP
    d = (f(h) - f(-h)) / (2 * h)
    for _ in range(HALVINGS):
        h /= 2
        d, prev = (f(h) - f(-h)) / (2 * h), d
        if abs(d - prev) <= AGREE:
            break
    return d


def boundary_point_gradient(fing: _Finger, geom: ReferenceGeometry, pose, src) -> np.ndarray:
    """∂b/∂q (3,) in the finger frame for a boundary :class:`~handopt.testing.reference.Source`:
    −(∂g/∂q)/(∂g/∂θ_a) at its configuration, g over the links that move along axis a; 0
    where g does not change with θ_a (|∂g/∂θ_a| ≤ :data:`STILL`). That needs a point short
    of contact, as bisection alone leaves it (``boundary_iterations`` ≤ 5), whose nearest
    point the joint does not move, e.g. the fixed base of a stretching P link."""
    a = src.axis

    def along_joint(dl):
        cfg = list(src.config)
        cfg[a] += dl
        return clearance(fing, geom, pose, cfg, a)

    def along_pose(m):
        return lambda dl: clearance(fing, geom, tuple(v + (dl if i == m else 0.0) for i, v in enumerate(pose)),
                                    src.config, a)

    dg_da = _derivative(along_joint)
    if abs(dg_da) <= STILL:
        return np.zeros(3)
    dg_dq = np.array([_derivative(along_pose(m)) for m in range(3)])
    return -dg_dq / dg_da


def node_gradients(fing: _Finger, geom: ReferenceGeometry, pose, iters: int, right: bool,
                   rotation_free: bool):
    """Energies, world-frame gradients and settled sources of every grid node as command.

    Parameters
    ----------
    fing, geom : the finger and the object geometry it sees (the mirrored shape for the
        right finger).
    pose : finger-frame object pose (:func:`~handopt.testing.reference.finger_pose`).
    right : map the gradient back to the world: the right finger sees (−x, y, −θ), so its
        ∂/∂x and ∂/∂θ flip sign.
    rotation_free : the object has continuous symmetry; ∂E/∂θ ≡ 0 exactly.

    Returns
    -------
    None when infeasible, else ``(E (N,) J, G (N, 3) ∂E_f/∂q in J/m, J/m, J/rad, sources)``
    with N = joint_samples**k nodes in C order.
    """
    N = fing.n ** fing.k
    E, ok, srcs = fing.energies(geom, pose, range(N), iters, return_sources=True)
    if not ok:
        return None
    db = {}  # ∂b/∂q per boundary source: many commands settle on the same one
    G = np.zeros((N, 3))
    for node, s in enumerate(srcs):
        if s.kind == "free":
            continue
        if s.index not in db:
            db[s.index] = boundary_point_gradient(fing, geom, pose, s)
        c_a = fing.config(np.unravel_index(node, (fing.n,) * fing.k))[s.axis]
        G[node] = fing.w[s.axis] * float(np.sign(s.value - c_a)) * db[s.index]
    if right:
        G[:, [0, 2]] *= -1.0
    if rotation_free:
        G[:, 2] = 0.0
    return np.array(E), G, srcs


def reference_finger_gradients(design: SerialDesign, shape, constants: Constants, res: Resolution,
                               pose_world, right: bool, iters: int = 40):
    """∂E_f/∂q of one finger at one world pose for every grid node as command.

    Parameters
    ----------
    design, shape, constants : the hand, the object and the model constants.
    res : only ``res.joint_samples`` is used.
    pose_world : (3,) object pose (m, m, rad).
    right : the right finger (mirror image) instead of the left.
    iters : bisection steps of the boundary points.

    Returns
    -------
    None when the pose is infeasible for this finger (or the design invalid), else
    (N, 3) float64: rows in C order over the joint grid, columns ∂/∂x, ∂/∂y (J/m),
    ∂/∂θ (J/rad), world frame. A circle's ∂/∂θ column is 0.
    """
    fing = _Finger(design, constants, res.joint_samples)
    if fing.open is None:
        return None
    geom = ReferenceGeometry(_mirror_shape(shape) if right else shape)
    out = node_gradients(fing, geom, finger_pose(design, pose_world, right), iters, right,
                         shape.symmetry_order == 0)
    return None if out is None else out[1]


def finger_wrenches(G: np.ndarray, L: float, two_d: bool) -> np.ndarray:
    """Wrenches −(∂E/∂x, ∂E/∂y, (1/L)·∂E/∂θ) (N) of gradient rows (m, 3); (m, 2) for
    objects with continuous symmetry (no torque axis)."""
    W = -np.asarray(G, float)
    W[:, 2] /= L
    return W[:, :2] if two_d else W


def _ball_radius(points):
    pts = [tuple(p) for p in points if not any(math.isnan(v) for v in p)]
    pts = np.array(sorted(set(pts)))
    if len(pts) == 0:
        return 0.0
    D = pts.shape[1]
    tol = 1e-7 * np.sqrt(len(pts)) * max(1e-300, np.abs(pts).max())
    if len(pts) < D + 1 or np.linalg.matrix_rank(pts - pts.mean(0), tol=tol) < D:
        return 0.0
    try:
        hull = ConvexHull(pts)
    except QhullError:
        return 0.0
    centre = pts[hull.vertices].mean(0)
    best = math.inf
    for simplex in hull.simplices:
        P = pts[simplex]
        # facet normal from the null space of the edge vectors
        normal = np.linalg.svd(P[1:] - P[0])[2][-1]
        if normal @ (centre - P[0]) > 0:
            normal = -normal
        best = min(best, float(normal @ P[0]))  # distance of origin to the plane (signed)
    return best if best > 1e-7 * np.abs(pts).max() else 0.0


def reference_minkowski_radius(WL, WR) -> float:
    """r(W_L ⊕ W_R) (N): the ball radius of the explicit set of every sum wL + wR.

    Parameters
    ----------
    WL, WR : (m, D) wrenches of the two fingers (rows with NaN are dropped).
    """
    sets = []
    for W in (WL, WR):
        W = np.asarray(W, float)
        W = W[~np.isnan(W).any(axis=1)]
        sets.append(np.unique(W, axis=0))  # the same set: duplicates only cost qhull time
    if min(len(s) for s in sets) == 0:
        return 0.0
    return _ball_radius((sets[0][:, None, :] + sets[1][None, :, :]).reshape(-1, sets[0].shape[1]))


def pose_wrench_sets(fing: _Finger, geoms, shape, poses, feasible, caged, cmds, iters: int) -> dict:
    """The wrench part of :func:`~handopt.testing.reference.reference_evaluate`.

    Parameters
    ----------
    geoms : (left, right) geometries (the right one of the mirrored shape).
    poses : (P, 3) world test poses; feasible : (P,) bool; caged : (C, P) bool of the
        sampled command pairs ``cmds`` (C, 2).

    Returns
    -------
    dict of ``grad_left``, ``grad_right`` (P, N, 3), ``W_test`` (C, P, D), ``radius``,
    ``radius_caged`` (P,) and ``cageable`` (P,) bool; NaN / 0 / False where infeasible.
    """
    two_d = shape.symmetry_order == 0
    P, N, C = len(poses), fing.n ** fing.k, len(cmds)
    G = np.full((2, P, N, 3), np.nan)
    W_test = np.full((C, P, 2 if two_d else 3), np.nan)
    radius, radius_caged, cageable = np.zeros(P), np.zeros(P), np.zeros(P, bool)
    for p in range(P):
        if not feasible[p]:
            continue
        for f, right in enumerate((False, True)):  # a feasible hand pose is feasible for both
            G[f, p] = node_gradients(fing, geoms[f], finger_pose(fing.design, poses[p], right), iters, right,
                                     two_d)[1]
        WL, WR = (finger_wrenches(G[f, p], shape.L, two_d) for f in range(2))
        radius[p] = reference_minkowski_radius(WL, WR)
        W_test[:, p] = WL[cmds[:, 0]] + WR[cmds[:, 1]]
        cageable[p] = bool(caged[:, p].any())
        radius_caged[p] = _ball_radius(W_test[caged[:, p], p]) if cageable[p] else 0.0
    return {"grad_left": G[0], "grad_right": G[1], "W_test": W_test, "radius": radius,
            "radius_caged": radius_caged, "cageable": cageable}
