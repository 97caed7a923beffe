"""Fractal Hand family: specification, geometry, kinematics, J_F, G and J_H.

Geometry (docs/model.md §7, Burdick & Tisdale, *The Fractal Hand–I*, §II–III)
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
x-axis, so the disc centre is at distance r − ρ (behind the joint when ρ > r, as with the
default ρ = 20 mm, r = 10 mm: a flat tip that rocks stably).  The fingertip frame F_k of the paper has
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

from handopt.families.fractal.contacts import object_contacts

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
    rho: float = 0.020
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
                    r: float = 0.010, rho: float = 0.020, k_s: float = 1e-3, k_c: float = 1e6,
                    F_a: float = 10.0, theta_lim: float = math.radians(60.0),
                    opening_max: float = 0.3, contact: str = "hertz") -> "FractalSpec":
        """Build a spec from the level-1 link size and a per-level scale factor.

        Level i (1 ≤ i ≤ n − 1) gets width ``d_w·level_scale^{i−1}`` and pitch
        ``d_p·level_scale^{i−1}`` (docs/model.md §7 default: halving, ``level_scale = 0.5``).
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
    dict with, per contact (one per tip at its nearest boundary point, and one more for
    every further wall a tip is within ρ of in a concave corner,
    :func:`handopt.families.fractal.contacts.object_contacts`): ``tip`` (m,) its tip, ascending;
    ``delta`` (m,) overlap ρ − distance, m (touching when > 0); ``normal`` (m, 2) world
    outward object normal; ``point`` (m, 2) the boundary point (the contact point), m;
    ``sdf``, ``grad_obj``; and ``p_obj`` (2nt, 2), the tip centres in the object frame,
    and the ``hand_fk`` dict under ``fk``.  For a convex object m = 2nt, in tip order.
    """
    q = np.asarray(q, dtype=float)
    fk = hand_fk(spec, Theta)
    p = _world_to_object(q, fk["centres"])
    tip, s, g, _ = object_contacts(shape, p, spec.rho, hessian=False)
    c, sn = math.cos(q[2]), math.sin(q[2])
    nw = np.stack([c * g[:, 0] - sn * g[:, 1], sn * g[:, 0] + c * g[:, 1]], axis=1)
    return {"tip": tip, "delta": spec.rho - s, "normal": nw, "point": fk["centres"][tip] - s[:, None] * nw,
            "sdf": s, "p_obj": p, "grad_obj": g, "fk": fk}


def grasp_map(spec: FractalSpec, shape, Theta, q) -> np.ndarray:
    """Frictionless grasp map G = [G₁ G₂] (paper eq. 7) for every contact.

    Column k is the wrench (F_x, F_y, M_z) on the object from a unit compressive normal
    force at contact k's point (:func:`tip_contacts`' order), in hybrid coordinates:
    world-aligned axes, moment about the object's reference point (x, y).  Equivalently
    Gᵀ = −∂δ/∂q.

    Returns
    -------
    ndarray, shape (3, m): m = 2^n for a convex object, one column per tip
    """
    tc = tip_contacts(spec, shape, Theta, q)
    w = -tc["normal"]
    arm = tc["point"] - np.asarray(q[:2], dtype=float)
    return np.stack([w[:, 0], w[:, 1], arm[:, 0] * w[:, 1] - arm[:, 1] * w[:, 0]], axis=0)


def hand_jacobian(spec: FractalSpec, shape, Theta, q) -> np.ndarray:
    """Frictionless fractal hand Jacobian J_H (paper §III-B), actuator column included.

    Row k maps Θ̇ to the velocity of contact k's tip along −n (into the object), i.e.
    W̃ᵀ T_{CB} J_F^C per finger plus the actuator column; J_H = ∂δ/∂Θ.

    Returns
    -------
    ndarray, shape (m, 2^{n+1} − 1): m contacts as in :func:`grasp_map`
    """
    tc = tip_contacts(spec, shape, Theta, q)
    return -np.einsum("ki,kij->kj", tc["normal"], tc["fk"]["dc"][tc["tip"]])
