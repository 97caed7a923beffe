"""Both fingers' exact wrench sets at the test poses of one design (§4, §6).

At each test pose q, finger f's wrench set W_f(q) is {w_f(c; q) : every grid node c}
(:mod:`handopt.families.serial.gradients`), and a sampled command pair's wrench is
w_L(c_L; q) + w_R(c_R; q). :class:`PoseWrenches` holds them;
:func:`handopt.families.serial.tables.iter_shared_hand_fields` computes them with the
energy tables (``with_sets=True``), shared across palms and the mirror finger.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handopt.families.serial.grids import PoseGrid

__all__ = ["PoseWrenches", "pose_indices_of_tests"]


@dataclass(frozen=True)
class PoseWrenches:
    """One design's wrenches at its test poses (C order over (x, y, θ), as ``E[:, mask]``).

    Attributes
    ----------
    left, right : (M_f, D) float64
        The fingers' distinct wrenches (N); pose p's are rows ``off_left[p]:off_left[p+1]``.
    off_left, off_right : (T + 1,) int64
    row_left, row_right : (T, C) int64
        Row of each sampled command's left / right wrench; −1 at infeasible poses.
    """

    left: np.ndarray
    off_left: np.ndarray
    row_left: np.ndarray
    right: np.ndarray
    off_right: np.ndarray
    row_right: np.ndarray


def pose_indices_of_tests(grid: PoseGrid) -> np.ndarray:
    """Flat pose indices (T,) of the test poses, C order over (x, y, θ)."""
    mask = np.broadcast_to(np.asarray(grid.test, bool)[:, :, None], grid.shape)
    return np.flatnonzero(mask.ravel())


def _to_wrench(g: np.ndarray, right: bool, L: float, D: int) -> np.ndarray:
    """Finger-frame gradients (M, 3) → world wrenches (M, D): w = −(∂x, ∂y, ∂θ/L) with the
    right finger's x and θ flipped (its frame is the mirror image)."""
    sx = -1.0 if right else 1.0
    out = np.empty((len(g), D))
    out[:, 0] = -sx * g[:, 0]
    out[:, 1] = -g[:, 1]
    if D == 3:
        out[:, 2] = -sx * g[:, 2] / L
    return out


def _gather(g, off, rows, slots, feas, T):
    """One design's rows of the kernel's outputs, renumbered: its feasible test poses are
    the kernel's rows ``slots``, whose node rows are ``rows`` (n, C). Returns (grads
    (M, 3), offsets (T + 1,), rows (T, C))."""
    counts = np.zeros(T, np.int64)
    counts[feas] = off[slots + 1] - off[slots]
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    shift = offsets[:-1][feas] - off[slots]  # new row = old row + shift, per pose
    src = np.arange(offsets[-1], dtype=np.int64) - np.repeat(shift, counts[feas])
    R = np.full((T, rows.shape[1]), -1, dtype=np.int64)
    R[feas] = np.where(rows >= 0, rows + shift[:, None], -1)
    return g[src], offsets, R
