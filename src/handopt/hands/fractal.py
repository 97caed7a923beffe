"""Fractal Hand family: specification, geometry, kinematics, J_F, G and J_H.

Geometry (DESIGN.md §7, Burdick & Tisdale, *The Fractal Hand–I*, §II–III)
-----------------------------------------------------------------------
Two planar fractal fingers of depth ``n`` face each other along the *closing axis*, which
is the world x-axis (y = 0).  Finger 1's base frame B₁ sits at (−a/2, 0) with its x-axis
pointing +x; finger 2's base frame B₂ is the mirror image of B₁ in the line x = 0, i.e. it
sits at (+a/2, 0), its x-axis points −x and its y-axis still points +y (B₂ is a reflected
frame).  Because of that reflection, a finger with joint angles θ has *the same*
coordinates in its own base frame whichever finger it is, so ``finger_fk`` and
``finger_jacobian`` are one function for both fingers; only the map to the world differs
(x ↦ −x and angles φ ↦ π − φ for finger 2, so positive θ₂ turns clockwise in the world).

Each finger is a binary tree of 2ⁿ − 1 passive revolute joints indexed by level as in the
paper: global index g = 2^{i−1} − 1 + (j − 1) for joint J_{i,j} (level i = 1..n,
j = 1..2^{i−1}); the parent of J_{i,j} is J_{i−1,⌈j/2⌉}.  A level-i link (i < n) is an
isosceles triangle with its apex at its parent joint; its children sit at
(d_p^i, +d_w^i/2) (odd j, "left") and (d_p^i, −d_w^i/2) (even j) in the link frame,
whose x-axis bisects them.  Fingertip link k (level n, joint J_{n,k}) carries a disc of
radius ρ whose outermost surface point F_k lies at distance r from J_{n,k} on the link's
x-axis, so the disc centre is at distance r − ρ.  The fingertip frame F_k of the paper has
its origin at that surface point and is aligned with the tip link.

Hand joint vector Θ = (θ₁, θ₂, a): 2·(2ⁿ − 1) passive joints then the actuator opening a,
2^{n+1} − 1 entries in all.  Fingertips are ordered finger 1's 2^{n−1} tips, then
finger 2's.

Sign conventions for contact quantities (used by G and J_H): the object's outward unit
normal at the contact is n; the overlap is δ = ρ − sdf(tip centre); a compressive normal
force f ≥ 0 pushes the object along −n.  Then, with q = (x, y, θ) in world coordinates,
``δ̇ = J_H Θ̇ − Gᵀ q̇`` and the net wrench on the object is ``G f``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit

__all__ = [
    "FractalSpec",
    "n_joints",
    "n_finger_joints",
    "n_tips",
    "N_ACTUATORS",
    "reach",
    "tree",
    "finger_fk",
    "finger_jacobian",
    "hand_fk",
    "tip_contacts",
    "grasp_map",
    "hand_jacobian",
    "object_sdf2",
]

N_ACTUATORS = 1
_M = np.array([[0.0, -1.0], [1.0, 0.0]])  # rotation by +90°, the paper's M (eq. 2)
CONTACT_MODELS = ("hertz", "linear")


@dataclass(frozen=True)
class FractalSpec:
    """One Fractal Hand design (two identical, mirrored fingers).

    Parameters
    ----------
    n : int
        Tree depth (≥ 1); each finger has 2ⁿ − 1 joints and 2^{n−1} fingertips.
    d_w, d_p : tuple of float, length n − 1
        Width (distance between the two child joints) and pitch (triangle height) of the
        level-1 … level-(n−1) triangle links, m.  Empty for n = 1 (the base joint carries
        the fingertip link directly).
    r : float
        Distance from a fingertip joint J_{n,k} to the tip's surface point F_k, m.
    rho : float
        Fingertip disc radius ρ = 1/κ, m.
    k_s : float
        Torsional spring at every passive joint (rest angle 0), N·m/rad; may be 0.
    k_c : float
        Contact stiffness: N/m^1.5 for "hertz" (f = k_c δ^{3/2}), N/m for "linear".
    F_a : float
        Constant closing force of the actuator, N (potential F_a·a).
    theta_lim : float
        Passive joint limit, rad; every joint is bounded to [−θ_lim, θ_lim].
    opening_max : float
        Actuator range is a ∈ [0, opening_max], m.
    contact : {"hertz", "linear"}
        Contact force law.
    """

    n: int = 4
    d_w: tuple = (0.04, 0.02, 0.01)
    d_p: tuple = (0.02, 0.01, 0.005)
    r: float = 0.010
    rho: float = 0.005
    k_s: float = 1e-3
    k_c: float = 1e6
    F_a: float = 10.0
    theta_lim: float = math.radians(60.0)
    opening_max: float = 0.3
    contact: str = "hertz"

    def __post_init__(self):
        object.__setattr__(self, "d_w", tuple(float(v) for v in self.d_w))
        object.__setattr__(self, "d_p", tuple(float(v) for v in self.d_p))
        if int(self.n) != self.n or self.n < 1:
            raise ValueError(f"fractal depth n must be an integer >= 1, got {self.n!r}")
        object.__setattr__(self, "n", int(self.n))
        if len(self.d_w) != self.n - 1 or len(self.d_p) != self.n - 1:
            raise ValueError(
                f"d_w and d_p need n - 1 = {self.n - 1} entries, got {len(self.d_w)} and {len(self.d_p)}")
        if any(v <= 0 for v in self.d_w + self.d_p):
            raise ValueError("link widths d_w and pitches d_p must be > 0")
        for name in ("r", "rho", "k_c", "F_a", "opening_max"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if self.k_s < 0:
            raise ValueError(f"k_s must be >= 0, got {self.k_s!r}")
        if not 0 < self.theta_lim <= math.pi:
            raise ValueError(f"theta_lim must be in (0, pi], got {self.theta_lim!r}")
        if self.contact not in CONTACT_MODELS:
            raise ValueError(f"contact must be one of {CONTACT_MODELS}, got {self.contact!r}")

    @classmethod
    def from_params(cls, n: int = 4, d_w: float = 0.04, d_p: float = 0.02, level_scale: float = 0.5,
                    r: float = 0.010, rho: float = 0.005, k_s: float = 1e-3, k_c: float = 1e6,
                    F_a: float = 10.0, theta_lim: float = math.radians(60.0),
                    opening_max: float = 0.3, contact: str = "hertz") -> "FractalSpec":
        """Build a spec from the level-1 link size and a per-level scale factor.

        Level i (1 ≤ i ≤ n − 1) gets width ``d_w·level_scale^{i−1}`` and pitch
        ``d_p·level_scale^{i−1}`` (DESIGN.md §7 default: halving, ``level_scale = 0.5``).
        All lengths in m, angles in rad.
        """
        if not level_scale > 0:
            raise ValueError(f"level_scale must be > 0, got {level_scale!r}")
        n = int(n)
        scale = [level_scale ** i for i in range(max(n - 1, 0))]
        return cls(n=n, d_w=tuple(d_w * s for s in scale), d_p=tuple(d_p * s for s in scale),
                   r=r, rho=rho, k_s=k_s, k_c=k_c, F_a=F_a, theta_lim=theta_lim,
                   opening_max=opening_max, contact=contact)


def n_finger_joints(spec: FractalSpec) -> int:
    """Passive joints per finger, 2ⁿ − 1."""
    return 2 ** spec.n - 1


def n_tips(spec: FractalSpec) -> int:
    """Fingertips per finger, 2^{n−1}."""
    return 2 ** (spec.n - 1)


def n_joints(spec: FractalSpec) -> int:
    """Hand joints including the actuator: 2·(2ⁿ − 1) + 1 = 2^{n+1} − 1."""
    return 2 * n_finger_joints(spec) + N_ACTUATORS


def reach(spec: FractalSpec) -> float:
    """Straight-finger distance from the base joint to the fingertip surface, m."""
    return float(sum(spec.d_p) + spec.r)


@dataclass(frozen=True)
class _Tree:
    parent: np.ndarray     # (nj,) parent global index, −1 for the base joint
    level: np.ndarray      # (nj,) 1-based level
    side: np.ndarray       # (nj,) +1 for odd j (left child), −1 for even j; 0 at the base
    anc: np.ndarray        # (nt, nj) bool, anc[k, g]: joint g is tip k's ancestor (or its own joint)
    deeper: np.ndarray     # (nj, nj) max(g, h): the deeper of two joints on one chain


@lru_cache(maxsize=None)
def tree(n: int) -> _Tree:
    """Index tables of the depth-n binary joint tree (cached per n)."""
    nj, nt = 2 ** n - 1, 2 ** (n - 1)
    parent = np.full(nj, -1)
    level = np.zeros(nj, dtype=int)
    side = np.zeros(nj, dtype=int)
    for i in range(1, n + 1):
        for j in range(1, 2 ** (i - 1) + 1):
            g = 2 ** (i - 1) - 1 + (j - 1)
            level[g] = i
            if i > 1:
                parent[g] = 2 ** (i - 2) - 1 + (j + 1) // 2 - 1
                side[g] = 1 if j % 2 == 1 else -1
    anc = np.zeros((nt, nj), dtype=bool)
    for k in range(nt):
        g = nj - nt + k
        while g >= 0:
            anc[k, g] = True
            g = parent[g]
    idx = np.arange(nj)
    deeper = np.maximum.outer(idx, idx)
    for arr in (parent, level, side, anc, deeper):
        arr.setflags(write=False)
    return _Tree(parent, level, side, anc, deeper)


def finger_fk(spec: FractalSpec, theta) -> dict:
    """Forward kinematics of one finger in its own base frame B_i.

    Parameters
    ----------
    spec : FractalSpec
    theta : array_like, shape (2ⁿ − 1,)
        Joint angles, rad, in level order.

    Returns
    -------
    dict with
        ``joints`` (nj, 2) joint positions, m; ``phi`` (nj,) absolute angle of the link
        each joint drives, rad; ``centres`` (nt, 2) tip disc centres, m; ``points`` (nt, 2)
        tip surface points F_k (origins of the fingertip frames), m; ``tip_phi`` (nt,)
        tip frame angles, rad.
    """
    theta = np.asarray(theta, dtype=float)
    t = tree(spec.n)
    nj, nt = theta.shape[0], n_tips(spec)
    P = np.zeros((nj, 2))
    phi = np.zeros(nj)
    phi[0] = theta[0]
    for i in range(2, spec.n + 1):
        lo, hi = 2 ** (i - 1) - 1, 2 ** i - 1
        par = t.parent[lo:hi]
        pp = phi[par]
        # child offset (d_p, ±d_w/2) of the parent's level-(i−1) triangle, rotated by the parent link
        ox, oy = spec.d_p[i - 2], t.side[lo:hi] * (spec.d_w[i - 2] / 2.0)
        c, s = np.cos(pp), np.sin(pp)
        P[lo:hi, 0] = P[par, 0] + c * ox - s * oy
        P[lo:hi, 1] = P[par, 1] + s * ox + c * oy
        phi[lo:hi] = pp + theta[lo:hi]
    tj = P[nj - nt:]
    tphi = phi[nj - nt:]
    u = np.stack([np.cos(tphi), np.sin(tphi)], axis=1)
    return {"joints": P, "phi": phi, "centres": tj + (spec.r - spec.rho) * u,
            "points": tj + spec.r * u, "tip_phi": tphi}


def finger_jacobian(spec: FractalSpec, theta) -> np.ndarray:
    """Fractal Finger Jacobian J_F (paper eq. 3) in hybrid velocity coordinates of B_i.

    Rows 3k, 3k+1, 3k+2 are (ẋ, ẏ, φ̇) of fingertip frame F_k (origin at the tip surface
    point); column g is joint g.  Block (k, g) is ξ = (M s, 1) with s the vector from
    joint g to F_k when g is an ancestor of tip k, else exactly 0 (eq. 3 pattern).

    Returns
    -------
    ndarray, shape (3·2^{n−1}, 2ⁿ − 1)
    """
    fk = finger_fk(spec, theta)
    anc = tree(spec.n).anc
    s = fk["points"][:, None, :] - fk["joints"][None, :, :]          # (nt, nj, 2)
    blocks = np.stack([-s[..., 1], s[..., 0], np.ones(s.shape[:2])], axis=1)  # (nt, 3, nj)
    blocks = np.where(anc[:, None, :], blocks, 0.0)
    return blocks.reshape(-1, anc.shape[1])


def hand_fk(spec: FractalSpec, Theta) -> dict:
    """World-frame kinematics of all fingertips of the hand.

    Parameters
    ----------
    Theta : array_like, shape (2^{n+1} − 1,)
        (θ₁, θ₂, a): joint angles (rad) of finger 1 and finger 2, then the opening a (m).

    Returns
    -------
    dict with
        ``centres`` (2nt, 2) tip disc centres, m; ``points`` (2nt, 2) tip surface points
        F_k, m; ``tip_phi`` (2nt,) world tip angles, rad; ``joints`` (2, nj, 2) world joint
        positions, m; ``dc`` (2nt, 2, nΘ) ∂(tip centre)/∂Θ; ``dphi`` (2nt, nΘ) ∂φ/∂Θ;
        ``anc`` (nt, nj) ancestor mask.  ∂²c/∂θ_g∂θ_h = −(c − P_{max(g,h)}) for ancestors
        g, h of the tip (both fingers; the mirror sign squares away), zero otherwise;
        callers contract it themselves using ``joints`` and ``tree(n).deeper``.
    """
    Theta = np.asarray(Theta, dtype=float)
    nj, nt = n_finger_joints(spec), n_tips(spec)
    a = Theta[-1]
    anc = tree(spec.n).anc
    nT = Theta.shape[0]
    centres = np.zeros((2 * nt, 2))
    points = np.zeros((2 * nt, 2))
    tphi = np.zeros(2 * nt)
    joints = np.zeros((2, nj, 2))
    dc = np.zeros((2 * nt, 2, nT))
    dphi = np.zeros((2 * nt, nT))
    for f, (sx, bx) in enumerate(((1.0, -a / 2.0), (-1.0, a / 2.0))):
        fk = finger_fk(spec, Theta[f * nj:(f + 1) * nj])
        sl = slice(f * nt, (f + 1) * nt)
        mirror = np.array([sx, 1.0])
        J = fk["joints"] * mirror + np.array([bx, 0.0])
        C = fk["centres"] * mirror + np.array([bx, 0.0])
        joints[f], centres[sl] = J, C
        points[sl] = fk["points"] * mirror + np.array([bx, 0.0])
        tphi[sl] = fk["tip_phi"] if sx > 0 else np.pi - fk["tip_phi"]
        # a positive joint rotation turns finger 1 counter-clockwise and mirrored finger 2 clockwise
        v = C[:, None, :] - J[None, :, :]                          # (nt, nj, 2)
        dcf = sx * np.stack([-v[..., 1], v[..., 0]], axis=1)      # (nt, 2, nj)
        dc[sl, :, f * nj:(f + 1) * nj] = np.where(anc[:, None, :], dcf, 0.0)
        dc[sl, 0, -1] = -0.5 * sx
        dphi[sl, f * nj:(f + 1) * nj] = sx * anc
    return {"centres": centres, "points": points, "tip_phi": tphi, "joints": joints,
            "dc": dc, "dphi": dphi, "anc": anc}


def _world_to_object(q, pts):
    c, s = math.cos(q[2]), math.sin(q[2])
    d = pts - np.asarray(q[:2], dtype=float)
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)


def tip_contacts(spec: FractalSpec, shape, Theta, q) -> dict:
    """Overlap, normal and contact point of every fingertip against the object at pose q.

    Parameters
    ----------
    shape : handopt.objects.Shape
        Object, in its own frame (centroid at the origin).
    q : array_like, shape (3,)
        Object pose (x, y, θ) in the world, m and rad.

    Returns
    -------
    dict with ``delta`` (2nt,) overlap ρ − sdf, m (contact when > 0); ``normal`` (2nt, 2)
    world outward object normal at the nearest boundary point; ``point`` (2nt, 2) that
    boundary point (the contact point), m; ``sdf``, ``p_obj`` (tip centres in the object
    frame) and the ``hand_fk`` dict under ``fk``.
    """
    q = np.asarray(q, dtype=float)
    fk = hand_fk(spec, Theta)
    p = _world_to_object(q, fk["centres"])
    s, g, _ = object_sdf2(shape, p, hessian=False)
    c, sn = math.cos(q[2]), math.sin(q[2])
    nw = np.stack([c * g[:, 0] - sn * g[:, 1], sn * g[:, 0] + c * g[:, 1]], axis=1)
    return {"delta": spec.rho - s, "normal": nw, "point": fk["centres"] - s[:, None] * nw,
            "sdf": s, "p_obj": p, "grad_obj": g, "fk": fk}


def grasp_map(spec: FractalSpec, shape, Theta, q) -> np.ndarray:
    """Frictionless grasp map G = [G₁ G₂] (paper eq. 7) for every fingertip.

    Column k is the wrench (F_x, F_y, M_z) on the object from a unit compressive normal
    force at tip k's contact point, in hybrid coordinates: world-aligned axes, moment
    about the object's reference point (x, y).  Equivalently Gᵀ = −∂δ/∂q.

    Returns
    -------
    ndarray, shape (3, 2^n)
    """
    tc = tip_contacts(spec, shape, Theta, q)
    w = -tc["normal"]
    arm = tc["point"] - np.asarray(q[:2], dtype=float)
    return np.stack([w[:, 0], w[:, 1], arm[:, 0] * w[:, 1] - arm[:, 1] * w[:, 0]], axis=0)


def hand_jacobian(spec: FractalSpec, shape, Theta, q) -> np.ndarray:
    """Frictionless fractal hand Jacobian J_H (paper §III-B), actuator column included.

    Row k maps Θ̇ to the velocity of tip k's contact point along −n (into the object), i.e.
    W̃ᵀ T_{CB} J_F^C per finger plus the actuator column; J_H = ∂δ/∂Θ.

    Returns
    -------
    ndarray, shape (2^n, 2^{n+1} − 1)
    """
    tc = tip_contacts(spec, shape, Theta, q)
    return -np.einsum("ki,kij->kj", tc["normal"], tc["fk"]["dc"])


# ------------------------------------------------------------------ object sdf kernel
# The contact model needs sdf, its gradient and its Hessian at every touching tip many
# times per solve; one compiled pass over the shape's primitive arrays gives all three in
# closed form (the Hessian of a distance to a curve of curvature κ at signed distance s is
# κ/(1 + κ s)·t tᵀ, t the tangent; polygon vertices and capsule ends are κ = ∞).
# Conventions match handopt.objects: min over primitives, outward gradient.

@njit(cache=True)
def _ell_closest(y0, y1, e0, e1):
    # Eberly, "Distance from a point to an ellipse" (2013); y ≥ 0, e0 ≥ e1 > 0
    if y1 > 0.0:
        if y0 > 0.0:
            z0, z1 = y0 / e0, y1 / e1
            g = z0 * z0 + z1 * z1 - 1.0
            if g == 0.0:
                return y0, y1
            r0 = (e0 / e1) ** 2
            n0 = r0 * z0
            s0 = z1 - 1.0
            s1 = 0.0 if g < 0.0 else math.hypot(n0, z1) - 1.0
            s = 0.5 * (s0 + s1)
            for _ in range(200):
                s = 0.5 * (s0 + s1)
                if s == s0 or s == s1:
                    break
                gg = (n0 / (s + r0)) ** 2 + (z1 / (s + 1.0)) ** 2 - 1.0
                if gg > 0.0:
                    s0 = s
                elif gg < 0.0:
                    s1 = s
                else:
                    break
            return r0 * y0 / (s + r0), y1 / (s + 1.0)
        return 0.0, e1
    num, den = e0 * y0, e0 * e0 - e1 * e1
    if num < den:
        x = num / den
        return e0 * x, e1 * math.sqrt(max(1.0 - x * x, 0.0))
    return e0, 0.0


@njit(cache=True)
def _seg(px, py, ax, ay, bx, by):
    # distance to a segment, closest point, and whether the closest point is an end
    ex, ey = bx - ax, by - ay
    l2 = ex * ex + ey * ey
    t = ((px - ax) * ex + (py - ay) * ey) / l2 if l2 > 0.0 else 0.0
    end = t <= 0.0 or t >= 1.0
    t = min(max(t, 0.0), 1.0)
    qx, qy = ax + t * ex, ay + t * ey
    return math.hypot(px - qx, py - qy), qx, qy, end


@njit(cache=True)
def _sdf2_kernel(P, C, E, K, V, offs, out_s, out_g, out_S):
    for i in range(P.shape[0]):
        px, py = P[i, 0], P[i, 1]
        best = np.inf
        gx, gy = 1.0, 0.0
        curv = 0.0  # Hessian = curv · t tᵀ, t ⊥ g
        for c in range(C.shape[0]):
            dx, dy = px - C[c, 0], py - C[c, 1]
            r = math.hypot(dx, dy)
            s = r - C[c, 2]
            if s < best:
                best = s
                if r > 0.0:
                    gx, gy, curv = dx / r, dy / r, 1.0 / r
                else:
                    gx, gy, curv = 1.0, 0.0, 0.0
        for e in range(E.shape[0]):
            ca, sa = math.cos(E[e, 4]), math.sin(E[e, 4])
            dx, dy = px - E[e, 0], py - E[e, 1]
            ux, uy = ca * dx + sa * dy, -sa * dx + ca * dy
            a, b = E[e, 2], E[e, 3]
            if a >= b:
                qx, qy = _ell_closest(abs(ux), abs(uy), a, b)
            else:
                qy, qx = _ell_closest(abs(uy), abs(ux), b, a)
            qx, qy = math.copysign(qx, ux), math.copysign(qy, uy)
            d = math.hypot(ux - qx, uy - qy)
            inside = (ux / a) ** 2 + (uy / b) ** 2 < 1.0
            s = -d if inside else d
            if s < best:
                best = s
                nx, ny = qx / (a * a), qy / (b * b)
                nn = math.hypot(nx, ny)
                nx, ny = nx / nn, ny / nn
                kap = a * b / ((a * a * qy * qy / (b * b) + b * b * qx * qx / (a * a)) ** 1.5)
                den = 1.0 + kap * s
                curv = kap / den if den > 1e-9 else 0.0
                gx, gy = ca * nx - sa * ny, sa * nx + ca * ny
        for k in range(K.shape[0]):
            d, qx, qy, end = _seg(px, py, K[k, 0], K[k, 1], K[k, 2], K[k, 3])
            s = d - K[k, 4]
            if s < best:
                best = s
                if d > 0.0:
                    gx, gy = (px - qx) / d, (py - qy) / d
                    curv = 1.0 / d if end else 0.0
                else:
                    ex, ey = K[k, 2] - K[k, 0], K[k, 3] - K[k, 1]
                    le = math.hypot(ex, ey)
                    gx, gy, curv = (-ey / le, ex / le, 0.0) if le > 0.0 else (1.0, 0.0, 0.0)
        for p_ in range(offs.shape[0] - 1):
            o0, o1 = offs[p_], offs[p_ + 1]
            dmin = np.inf
            bx_ = by_ = 0.0
            bend = False
            bnx = bny = 0.0
            inside = False
            for j in range(o0, o1):
                jn = j + 1 if j + 1 < o1 else o0
                ax, ay, cx, cy = V[j, 0], V[j, 1], V[jn, 0], V[jn, 1]
                d, qx, qy, end = _seg(px, py, ax, ay, cx, cy)
                if d < dmin:
                    dmin, bx_, by_, bend = d, qx, qy, end
                    le = math.hypot(cx - ax, cy - ay)
                    bnx, bny = (cy - ay) / le, -(cx - ax) / le
                if (ay > py) != (cy > py):
                    if px < ax + (py - ay) * (cx - ax) / (cy - ay):
                        inside = not inside
            sg = -1.0 if inside else 1.0
            s = sg * dmin
            if s < best:
                best = s
                if dmin > 0.0:
                    gx, gy = sg * (px - bx_) / dmin, sg * (py - by_) / dmin
                    curv = sg / dmin if bend else 0.0
                else:
                    gx, gy, curv = bnx, bny, 0.0
        out_s[i] = best
        out_g[i, 0], out_g[i, 1] = gx, gy
        out_S[i, 0, 0] = curv * gy * gy
        out_S[i, 0, 1] = out_S[i, 1, 0] = -curv * gx * gy
        out_S[i, 1, 1] = curv * gx * gx


def _prim(shape, name, ncol):
    a = getattr(shape, name, None)
    if a is None or np.size(a) == 0:
        return np.zeros((0, ncol))
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64).reshape(-1, ncol))


def object_sdf2(shape, p, *, hessian: bool = True, fd_step: float = 1e-6):
    """Signed distance, unit outward gradient and Hessian of ``shape`` at object-frame points.

    Uses the shape's primitive arrays (``circles``, ``ellipses``, ``capsules``,
    ``poly_vertices``, ``poly_offsets``; handopt.objects conventions) in closed form.  A
    shape without them falls back to ``shape.sdf``/``shape.sdf_grad`` and a central
    difference (step ``fd_step``, m) of the gradient for the Hessian.

    Parameters
    ----------
    p : (m, 2) points in the object frame, m.

    Returns
    -------
    s (m,) m; g (m, 2) unit; S (m, 2, 2) 1/m (None when ``hessian`` is False on the
    fallback path).
    """
    p = np.ascontiguousarray(np.asarray(p, dtype=np.float64).reshape(-1, 2))
    if hasattr(shape, "poly_offsets") and hasattr(shape, "circles"):
        offs = getattr(shape, "poly_offsets")
        offs = np.zeros(1, np.int64) if offs is None or np.size(offs) == 0 else \
            np.ascontiguousarray(np.asarray(offs, dtype=np.int64).ravel())
        m = p.shape[0]
        s, g, S = np.empty(m), np.empty((m, 2)), np.empty((m, 2, 2))
        _sdf2_kernel(p, _prim(shape, "circles", 3), _prim(shape, "ellipses", 5),
                     _prim(shape, "capsules", 5), _prim(shape, "poly_vertices", 2), offs, s, g, S)
        return s, g, S
    s = np.asarray(shape.sdf(p), dtype=float)
    g = np.asarray(shape.sdf_grad(p), dtype=float)
    g = g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-300)
    if not hessian:
        return s, g, None
    m, h = p.shape[0], fd_step
    ex, ey = np.array([h, 0.0]), np.array([0.0, h])
    gg = np.asarray(shape.sdf_grad(np.concatenate([p + ex, p - ex, p + ey, p - ey])), dtype=float)
    S = np.empty((m, 2, 2))
    S[:, :, 0] = (gg[:m] - gg[m:2 * m]) / (2 * h)
    S[:, :, 1] = (gg[2 * m:3 * m] - gg[3 * m:]) / (2 * h)
    return s, g, 0.5 * (S + S.transpose(0, 2, 1))
