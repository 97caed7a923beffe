"""Wrench fields: w(c; q) = −(∂E/∂x, ∂E/∂y, (1/L)∂E/∂θ) of sampled command pairs (§3–4).

The gradients are exact (:mod:`handopt.families.serial.gradients`): a pair's wrench is
the sum of its fingers' wrenches. For inspection and figures; the sweep needs them only
at the test poses (:mod:`handopt.families.serial.wrench_sets`).
"""
from __future__ import annotations

import numpy as np

from handopt.config import Constants, Resolution
from handopt.families.serial.gradients import finger_gradients, wrenches
from handopt.families.serial.grids import PoseGrid

__all__ = ["wrench_field", "pair_wrenches"]


def pair_wrenches(fm, shape, poses: np.ndarray, commands: np.ndarray, constants: Constants,
                  iters: int) -> np.ndarray:
    """Wrench of each command pair at world poses.

    Parameters
    ----------
    fm : a valid FingerModel; poses : (P, 3) world poses (m, m, rad);
    commands : (C, 2) int64 node pairs (left, right).

    Returns
    -------
    (C, P, D) float64 (N), D = 2 for objects with continuous symmetry else 3; NaN rows
    where the pose is infeasible for either finger.
    """
    two_d = shape.symmetry_order == 0
    D = 2 if two_d else 3
    out = np.zeros((len(commands), len(poses), D))
    ok = np.ones(len(poses), bool)
    for side, right in ((0, False), (1, True)):
        fg = finger_gradients(fm, shape, poses, constants, iters, right, cmd_nodes=commands[:, side])
        ok &= fg.feasible
        w = wrenches(fg.grads, float(shape.L), two_d) if len(fg.grads) else np.zeros((0, D))
        rows = fg.node_grad.T  # (C, P)
        out += np.where((rows >= 0)[..., None], w[np.maximum(rows, 0)] if len(w) else 0.0, 0.0)
    out[:, ~ok] = np.nan
    return out


def wrench_field(fm, shape, grid: PoseGrid, commands: np.ndarray, feasible: np.ndarray,
                 constants: Constants, res: Resolution) -> np.ndarray:
    """Wrench of every sampled command pair at every grid pose.

    Returns
    -------
    (C, nx, ny, nt, D) float64 (N); NaN rows where the hand is infeasible.
    """
    W = pair_wrenches(fm, shape, grid.poses(), commands, constants, res.boundary_iterations)
    W[:, ~np.asarray(feasible).ravel()] = np.nan
    return W.reshape((len(commands),) + grid.shape + (W.shape[-1],))
