"""The object pose grid and the sampled commands of a resolution (docs/model.md §4)."""
from __future__ import annotations

import hashlib
import math
import warnings
from dataclasses import dataclass

import numpy as np

from handopt.config.models import Resolution
from handopt.objects.orientations import orientation_count, orientations

__all__ = ["PoseGrid", "pose_grid", "sample_commands", "command_seed", "design_commands", "orientations",
           "orientation_count"]


@dataclass(frozen=True)
class PoseGrid:
    """Regular (x, y, θ) grid of object poses.

    Attributes
    ----------
    xs, ys : (nx,), (ny,) metres; thetas : (nt,) radians over one symmetry period.
    period : float
        Symmetry period (rad); 2π for asymmetric objects, 0 for circles (one θ).
    test : (nx, ny) bool
        Poses inside the test box (all orientations are test poses).
    """

    xs: np.ndarray
    ys: np.ndarray
    thetas: np.ndarray
    period: float
    test: np.ndarray

    @property
    def shape(self) -> tuple:
        return (len(self.xs), len(self.ys), len(self.thetas))

    @property
    def steps(self) -> tuple:
        ht = self.thetas[1] - self.thetas[0] if len(self.thetas) > 1 else (self.period or 2 * math.pi)
        return (self.xs[1] - self.xs[0], self.ys[1] - self.ys[0], ht)

    def theta_index(self, theta: float) -> int:
        """Index of the orientation of ``theta`` (rad): the nearest modulo the symmetry
        period (the grid covers one period from about −step/2, so an angle outside it is
        the same orientation as one inside)."""
        if not self.period:
            return 0
        diff = np.remainder(self.thetas - theta + 0.5 * self.period, self.period) - 0.5 * self.period
        return int(np.argmin(np.abs(diff)))

    def poses(self) -> np.ndarray:
        """All poses, (nx·ny·nt, 3), C-order over (x, y, θ)."""
        X, Y, T = np.meshgrid(self.xs, self.ys, self.thetas, indexing="ij")
        return np.stack([X.ravel(), Y.ravel(), T.ravel()], axis=1)


def _axis(lo, hi, step, shift=0.0):
    n = int(round((hi - lo) / step)) + 1
    return lo + shift + step * np.arange(n)


def pose_grid(res: Resolution, symmetry_order: int, anchor=None) -> PoseGrid:
    """The pose grid for an object of the given rotational symmetry order.

    ``anchor=(x, y, θ)`` shifts the grid (by less than a step) so that this pose is a
    grid node — how an off-grid pose is evaluated with the grid steps around it.
    """
    h = res.pose_step
    sx = sy = st = 0.0
    if anchor is not None:
        sx = (anchor[0] - res.pose_box.x[0]) - h * round((anchor[0] - res.pose_box.x[0]) / h)
        sy = (anchor[1] - res.pose_box.y[0]) - h * round((anchor[1] - res.pose_box.y[0]) / h)
        # an anchor on the lattice up to rounding gives the unshifted grid, bit for bit, so a
        # pose inspected there and the same node of a sweep or map are the same numbers
        sx = 0.0 if abs(sx) <= 1e-9 * h else sx
        sy = 0.0 if abs(sy) <= 1e-9 * h else sy
    xs = _axis(*res.pose_box.x, h, sx)
    ys = _axis(*res.pose_box.y, h, sy)
    if symmetry_order == 0:
        period = 0.0
        thetas = np.array([anchor[2] if anchor is not None else 0.0])
    else:
        period = 2 * math.pi / symmetry_order
        nt = orientation_count(period, res.angle_step)
        ht = period / nt
        if anchor is not None:
            st = anchor[2] - ht * round(anchor[2] / ht)
            st = 0.0 if abs(st) <= 1e-9 * ht else st
        thetas = st + ht * np.arange(nt)
    tol = 1e-9
    tx = (xs >= res.test_box.x[0] - tol) & (xs <= res.test_box.x[1] + tol)
    ty = (ys >= res.test_box.y[0] - tol) & (ys <= res.test_box.y[1] + tol)
    return PoseGrid(xs, ys, thetas, period, tx[:, None] & ty[None, :])


def coverage_warnings(res: Resolution) -> list[str]:
    """Where the pose lattice (anchored at the pose box's lower corner) misses an edge of
    the test box by more than rounding: the test poses then cover a smaller, possibly
    lopsided region, and H averages over it (a symmetric hand scores x and −x unequally).

    >>> from handopt.config.models import Resolution
    >>> coverage_warnings(Resolution())
    []
    >>> len(coverage_warnings(Resolution(pose_step=0.006667)))
    1
    """
    grid = pose_grid(res, 0)
    covered = []
    for axis, nodes, inside in (("x", grid.xs, grid.test.any(axis=1)), ("y", grid.ys, grid.test.any(axis=0))):
        lo, hi = getattr(res.test_box, axis)
        first, last = nodes[inside][[0, -1]]
        if first - lo > 1e-9 or hi - last > 1e-9:
            covered.append(f"{axis} [{first:.6g}, {last:.6g}] of [{lo:g}, {hi:g}]")
    if not covered:
        return []
    return [f"handopt: warning: resolution.pose_step {res.pose_step * 1e3:g} mm puts no grid pose on some edge of "
            f"the test box (the grid starts at the pose box's lower corner): test poses cover "
            f"{' and '.join(covered)} m, and H averages over that; a step dividing the distances from the "
            f"pose box's corner to the test box's edges covers all of it"]


def command_seed(seed: int, design_id: str) -> int:
    """Integer seed of a design's command sample: hash of (sweep seed, design_id)."""
    return int(hashlib.sha256(f"{int(seed)}:{design_id}".encode()).hexdigest()[:16], 16)


def _sobol(dim: int, count: int, rng) -> np.ndarray:
    from scipy.stats import qmc

    if count <= 0:
        return np.empty((0, dim))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # balance warning for non powers of two
        return qmc.Sobol(d=dim, scramble=True, seed=rng).random(count)


def sample_commands(is_prismatic, joint_samples: int, count: int, symmetric_fraction: float,
                    seed: int) -> np.ndarray:
    """Command pairs as flat grid-node indices of (left, right) fingers.

    ``count`` pairs from a scrambled Sobol sequence (a ``symmetric_fraction`` of them with
    c_R = c_L), then all-open and all-closed.

    Returns
    -------
    (count + 2, 2) int64
    """
    prism = np.asarray(is_prismatic, bool)
    k = len(prism)
    n = joint_samples
    rng = np.random.default_rng(seed)
    n_sym = int(round(count * symmetric_fraction))
    n_asym = count - n_sym
    strides = n ** np.arange(k - 1, -1, -1)

    def to_nodes(u):
        idx = np.minimum((u * n).astype(np.int64), n - 1)
        return idx @ strides

    sym = to_nodes(_sobol(k, n_sym, rng))
    asym = _sobol(2 * k, n_asym, rng)
    left = np.concatenate([sym, to_nodes(asym[:, :k])]) if n_asym else sym
    right = np.concatenate([sym, to_nodes(asym[:, k:])]) if n_asym else sym
    open_node = int(np.where(prism, 0, n - 1) @ strides)
    closed_node = int(np.where(prism, n - 1, 0) @ strides)
    pairs = np.stack([left, right], axis=1).astype(np.int64)
    extra = np.array([[open_node, open_node], [closed_node, closed_node]], dtype=np.int64)
    return np.concatenate([pairs, extra])


def design_commands(fm, res: Resolution, seed: int, design_id: str) -> np.ndarray:
    """The sampled command pairs of one design (docs/model.md §4): :func:`sample_commands`
    over the finger model ``fm``'s grid, seeded by the sweep seed and the design_id.

    Returns
    -------
    (res.commands + 2, 2) int64
        Flat grid-node indices (left, right); the last two rows are all-open and
        all-closed.
    """
    return sample_commands(fm.grid.is_prismatic, res.joint_samples, res.commands, res.symmetric_fraction,
                           command_seed(seed, design_id))
