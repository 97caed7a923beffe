"""Serial (Model W) hands: the 14 topologies, their joint grids and kinematics.

A hand is two identical fingers mirrored about the y-axis on a palm of width ``p``
(docs/model.md §3). Everything here is expressed in the *finger frame*: the left finger's
base at the origin, palm running from the origin to ``(p, 0)``. The right finger with the
object at world pose ``(x, y, θ)`` is the left finger with the mirrored object at
``(-x + p/2, y, -θ)`` (see :func:`finger_frame_poses`), so one set of finger functions
serves both.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from handopt.config.models import SERIAL_TOPOLOGIES, Constants

__all__ = [
    "SERIAL_TOPOLOGIES",
    "SerialDesign",
    "FingerGrid",
    "finger_grid",
    "link_segments",
    "palm_admissible",
    "open_configuration",
    "finger_frame_poses",
    "world_link_segments",
    "design_from_params",
]


#: Angle (rad) that link 1 must keep from the palm direction. Link 1 is jointed at the
#: palm's end, so the two capsules overlap near the joint by construction; the link
#: penetrates the palm when its axis enters the palm capsule (radius r) outside the
#: joint's own disc (radius 2r), i.e. when 2r·sin β < r: a heading within 30° of the palm.
PALM_CLEARANCE_ANGLE = math.radians(30.0)


@dataclass(frozen=True)
class SerialDesign:
    """One serial hand design.

    Parameters
    ----------
    topology : str
        Joint letters from base to tip, e.g. ``"RRP"``.
    palm : float
        Palm width p (m).
    d : tuple of float
        Link lengths d_j (m), one per joint.
    phi : tuple of float
        Offset angles φ_j (rad), one per joint.
    """

    topology: str
    palm: float
    d: tuple
    phi: tuple

    def __post_init__(self):
        if self.topology not in SERIAL_TOPOLOGIES:
            raise ValueError(f"unknown topology {self.topology!r}; expected one of {', '.join(SERIAL_TOPOLOGIES)}")
        k = len(self.topology)
        object.__setattr__(self, "d", tuple(float(v) for v in self.d))
        object.__setattr__(self, "phi", tuple(float(v) for v in self.phi))
        if len(self.d) != k or len(self.phi) != k:
            raise ValueError(f"topology {self.topology} needs {k} values of d and phi, "
                             f"got {len(self.d)} and {len(self.phi)}")
        if not (self.palm > 0) or any(not (v > 0) for v in self.d):
            raise ValueError("palm width and link lengths must be positive")
        if not all(math.isfinite(v) for v in (self.palm, *self.d, *self.phi)):
            raise ValueError("design parameters must be finite")

    @property
    def n_joints(self) -> int:
        return len(self.topology)

    def params(self) -> dict:
        """Parameters as result columns (per-joint values as lists)."""
        return {"palm": self.palm, "d": list(self.d), "phi": list(self.phi)}


@dataclass(frozen=True)
class FingerGrid:
    """The joint grid of one finger.

    Attributes
    ----------
    is_prismatic : (k,) bool
    values : list of (n,) arrays
        Grid values per joint (rad for R, m of extension for P).
    weights : (k,) float
        Actuator energy per unit joint error, τK (R) or FK (P): U = Σ w_j |θ_j − c_j|.
    shape : tuple
        Grid shape (n,)*k; flat node index is C-order (joint 1 slowest).
    nominal_open : (k,) float
        R joints at θ_max, P joints retracted.
    closed : (k,) float
        R joints at θ_min, P joints fully extended.
    """

    is_prismatic: np.ndarray
    values: list
    weights: np.ndarray
    shape: tuple
    nominal_open: np.ndarray = field(repr=False)
    closed: np.ndarray = field(repr=False)

    @property
    def n_nodes(self) -> int:
        return int(np.prod(self.shape))

    def node_values(self) -> np.ndarray:
        """All grid configurations, (n_nodes, k), C-order."""
        mesh = np.meshgrid(*self.values, indexing="ij")
        return np.stack([m.ravel() for m in mesh], axis=1)

    def snap(self, config) -> tuple:
        """Nearest grid index per joint for a configuration (k,)."""
        return tuple(int(np.argmin(np.abs(v - c))) for v, c in zip(self.values, config))


def finger_grid(topology: str, constants: Constants, joint_samples: int) -> FingerGrid:
    """Joint grid of a finger of ``topology`` with ``joint_samples`` values per joint."""
    prism = np.array([c == "P" for c in topology])
    values, weights = [], []
    for p in prism:
        if p:
            values.append(np.linspace(0.0, constants.stroke, joint_samples))
            weights.append(constants.force * constants.transmission)
        else:
            values.append(np.linspace(constants.theta_min, constants.theta_max, joint_samples))
            weights.append(constants.torque * constants.transmission)
    nominal = np.array([0.0 if p else constants.theta_max for p in prism])
    closed = np.array([constants.stroke if p else constants.theta_min for p in prism])
    return FingerGrid(prism, values, np.array(weights), (joint_samples,) * len(topology), nominal, closed)


def link_segments(design: SerialDesign, thetas: np.ndarray) -> np.ndarray:
    """Left-finger link segments in the finger frame (base at the origin).

    Parameters
    ----------
    thetas : (m, k) array
        Joint values.

    Returns
    -------
    (m, k, 4) array
        Per configuration and link, ``[x0, y0, x1, y1]`` in metres.
    """
    thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
    m, k = thetas.shape
    out = np.empty((m, k, 4))
    px = np.zeros(m)
    py = np.zeros(m)
    alpha = np.full(m, math.pi / 2)
    for j, kind in enumerate(design.topology):
        if kind == "R":
            alpha = alpha + design.phi[j] + thetas[:, j]
            length = np.full(m, design.d[j])
        else:
            alpha = alpha + design.phi[j]
            length = design.d[j] + thetas[:, j]
        qx = px + length * np.cos(alpha)
        qy = py + length * np.sin(alpha)
        out[:, j, 0], out[:, j, 1], out[:, j, 2], out[:, j, 3] = px, py, qx, qy
        px, py = qx, qy
    return out


def _seg_seg_dist(a0, a1, b0, b1):
    """Distance between segments (vectorised over leading axis; inputs (m, 2))."""
    def pt_seg(p, s0, s1):
        d = s1 - s0
        dd = np.einsum("ij,ij->i", d, d)
        t = np.where(dd > 0, np.einsum("ij,ij->i", p - s0, d) / np.where(dd > 0, dd, 1), 0.0)
        t = np.clip(t, 0.0, 1.0)
        return np.hypot(*(p - s0 - t[:, None] * d).T)

    def cross(o, a, b):
        return (a[:, 0] - o[:, 0]) * (b[:, 1] - o[:, 1]) - (a[:, 1] - o[:, 1]) * (b[:, 0] - o[:, 0])

    d1, d2 = cross(b0, b1, a0), cross(b0, b1, a1)
    d3, d4 = cross(a0, a1, b0), cross(a0, a1, b1)
    inter = (d1 * d2 < 0) & (d3 * d4 < 0)
    dist = np.minimum.reduce([pt_seg(a0, b0, b1), pt_seg(a1, b0, b1), pt_seg(b0, a0, a1), pt_seg(b1, a0, a1)])
    return np.where(inter, 0.0, dist)


def palm_admissible(design: SerialDesign, thetas: np.ndarray, constants: Constants) -> np.ndarray:
    """Whether each configuration keeps every link out of the palm.

    Link 1 is jointed to the palm's end, so its capsule always touches the palm there;
    it is admissible when its heading keeps at least :data:`PALM_CLEARANCE_ANGLE` from
    the palm direction (+x). Links j ≥ 2 must not come closer than 2·r_link to the palm
    segment.

    Returns
    -------
    (m,) bool
    """
    seg = link_segments(design, thetas)
    m, k, _ = seg.shape
    d1 = seg[:, 0, 2:] - seg[:, 0, :2]
    heading_cos = d1[:, 0] / np.maximum(np.hypot(d1[:, 0], d1[:, 1]), 1e-300)
    ok = heading_cos <= math.cos(PALM_CLEARANCE_ANGLE) + 1e-12
    p0 = np.zeros((m, 2))
    p1 = np.tile([design.palm, 0.0], (m, 1))
    for j in range(1, k):
        ok &= _seg_seg_dist(seg[:, j, :2], seg[:, j, 2:], p0, p1) >= 2 * constants.r_link
    return ok


def open_configuration(design: SerialDesign, grid: FingerGrid, admissible: np.ndarray) -> int:
    """Flat grid index of θ_open, or -1 when no configuration is admissible.

    The admissible node nearest the nominal open pose in the U-metric; ties go to the
    lowest index (docs/model.md §3).
    """
    nodes = grid.node_values()
    cost = np.abs(nodes - grid.nominal_open) @ grid.weights
    cost = np.where(admissible, cost, np.inf)
    if not np.isfinite(cost).any():
        return -1
    best = cost.min()
    # Float sums of equal-cost configurations can differ in the last bit; ties are meant.
    return int(np.flatnonzero(cost <= best + 1e-12 * max(1.0, best))[0])


def finger_frame_poses(poses: np.ndarray, palm: float, right: bool) -> np.ndarray:
    """World object poses (n, 3) as seen from a finger's frame.

    The left finger's base is at (−p/2, 0): shift x by +p/2. The right finger is the
    left finger of the mirrored world: (x, y, θ) → (−x + p/2, y, −θ), with the object
    mirrored too (the caller passes the mirrored shape).
    """
    poses = np.asarray(poses, dtype=float)
    out = poses.copy()
    if right:
        out[:, 0] = -poses[:, 0] + palm / 2
        out[:, 2] = -poses[:, 2]
    else:
        out[:, 0] = poses[:, 0] + palm / 2
    return out


def world_link_segments(design: SerialDesign, theta_left, theta_right) -> tuple[np.ndarray, np.ndarray]:
    """Both fingers' link segments in the world frame, each (k, 4)."""
    left = link_segments(design, np.asarray(theta_left, float)[None])[0].copy()
    right = link_segments(design, np.asarray(theta_right, float)[None])[0].copy()
    left[:, [0, 2]] -= design.palm / 2
    right[:, [0, 2]] = design.palm / 2 - right[:, [0, 2]]
    return left, right


def design_from_params(topology: str, params: dict) -> SerialDesign:
    """A :class:`SerialDesign` from result-column parameters (``palm``, ``d_j``,
    ``phi_j``; SI).

    >>> design_from_params("RP", {"palm": 0.08, "d_1": 0.04, "d_2": 0.03, "phi_1": 0.0, "phi_2": 0.5}).d
    (0.04, 0.03)
    """
    k = len(topology)
    return SerialDesign(topology, params["palm"], tuple(params[f"d_{j + 1}"] for j in range(k)),
                        tuple(params[f"phi_{j + 1}"] for j in range(k)))
