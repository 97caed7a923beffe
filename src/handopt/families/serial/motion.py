"""Quasi-static motion of the object on one command's energy map (docs/model.md §11).

Under command c the object steps from a feasible grid pose to the lowest of its 26 grid
neighbours while that lowers E_c by more than ``eps_move``, and stops at a rest pose (a
local minimum) or escapes at the x/y border of the pose box. Documented wrappers over
:mod:`handopt.families.serial.kernels.motion`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handopt.families.serial.grids import PoseGrid
from handopt.families.serial.kernels.motion import ESCAPED, walk

__all__ = ["Walk", "quasi_static_walk", "endpoint_share", "nearest_pose", "pose_of", "ESCAPED"]


@dataclass(frozen=True)
class Walk:
    """One quasi-static walk.

    Attributes
    ----------
    poses : (n,) int64
        Flat grid indices visited, start first.
    theta_steps : (n,) int64
        θ index step into each pose (−1, 0, +1; the first 0): their cumulative sum
        unwraps θ along the walk.
    energies : (n,) float64
        E_c at each pose (J), strictly falling by more than ``eps_move`` per step.
    end : int
        The rest pose's flat index, or :data:`ESCAPED`.
    """

    poses: np.ndarray
    theta_steps: np.ndarray
    energies: np.ndarray
    end: int

    @property
    def escaped(self) -> bool:
        return self.end == ESCAPED

    @property
    def winding(self) -> int:
        """The rotation the walk gave the object, in θ steps (unwrapped)."""
        return int(self.theta_steps.sum())


def quasi_static_walk(E_c: np.ndarray, start: int, eps_move: float) -> Walk:
    """The walk under one command's energy map from a feasible grid pose.

    Parameters
    ----------
    E_c : (nx, ny, nt) float64
        Energies of one command (J), +inf at infeasible poses.
    start : int
        Flat index of a feasible start pose (C order over (x, y, θ)).
    eps_move : float
        Least energy drop (J) of a step.

    >>> E = np.full((3, 3, 1), 1.0); E[1, 1, 0] = 0.5
    >>> quasi_static_walk(E, 4, 1e-6).end   # the centre is a rest pose
    4
    >>> quasi_static_walk(E, 0, 1e-6).escaped  # a corner is on the border
    True
    """
    e = np.ascontiguousarray(E_c, dtype=np.float64)
    nx, ny, nt = e.shape
    flat = e.ravel()
    if not np.isfinite(flat[start]):
        raise ValueError(f"start pose {start} is infeasible")
    poses, steps, end = walk(flat, nx, ny, nt, int(start), float(eps_move))
    return Walk(poses, steps, flat[poses], int(end))


def endpoint_share(E_c: np.ndarray, pose: int) -> float:
    """100 · (E_c(pose) − min E_c) / (max E_c − min E_c), extrema over the feasible poses
    (the study's endpoint energy share, docs/model.md §11); 0 on a flat map.

    >>> endpoint_share(np.array([[[0.0, 1.0, np.inf, 0.25]]]), 3)
    25.0
    """
    e = np.asarray(E_c, dtype=np.float64).ravel()
    fin = e[np.isfinite(e)]
    lo, hi = float(fin.min()), float(fin.max())
    return 0.0 if hi <= lo else 100.0 * (float(e[pose]) - lo) / (hi - lo)


def nearest_pose(grid: PoseGrid, q) -> tuple[int, tuple[float, float, float]]:
    """The flat index of the grid pose nearest ``q = (x, y, θ)`` (θ modulo the symmetry
    period) and that grid pose."""
    i = int(np.argmin(np.abs(grid.xs - q[0])))
    j = int(np.argmin(np.abs(grid.ys - q[1])))
    t = grid.theta_index(q[2])
    nx, ny, nt = grid.shape
    return (i * ny + j) * nt + t, (float(grid.xs[i]), float(grid.ys[j]), float(grid.thetas[t]))


def pose_of(grid: PoseGrid, q: int) -> tuple[float, float, float]:
    """The (x, y, θ) of flat grid index ``q``."""
    i, j, t = np.unravel_index(int(q), grid.shape)
    return float(grid.xs[i]), float(grid.ys[j]), float(grid.thetas[t])
