"""Exact pose gradients of the fingers' energies (serial revision 2, docs/model.md §4).

:func:`finger_gradients` is the documented wrapper over the numba kernel
:func:`handopt.families.serial.kernels.gradients.finger_gradient_sets`: for a finger at
world poses it gives the distinct gradients ∂E_f/∂q over every grid node as command
(the finger's wrench set, §6) and the row each wanted command settles with.
:func:`wrenches` turns gradients into wrenches.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handopt.config import Constants
from handopt.families.serial.design import finger_frame_poses
from handopt.families.serial.kernels.collide import palm_clear
from handopt.families.serial.kernels.gradients import finger_gradient_sets
from handopt.families.serial.packing import pack_shape

__all__ = ["FingerGradients", "finger_gradients", "finger_frame_gradients", "to_world", "wrenches"]


@dataclass(frozen=True)
class FingerGradients:
    """One finger's exact energy gradients at a list of poses.

    Attributes
    ----------
    feasible : (P,) bool
        The object keeps off the palm and the finger's open configuration.
    offsets : (P + 1,) int64
        Pose p's distinct gradients are ``grads[offsets[p]:offsets[p + 1]]`` (the first
        is the free nodes' zero gradient; none where infeasible).
    grads : (M, 3) float64
        ∂E_f/∂q, world frame (J/m, J/m, J/rad).
    node_grad : (P, C) int64
        Row of ``grads`` of each command node; −1 where infeasible.
    """

    feasible: np.ndarray
    offsets: np.ndarray
    grads: np.ndarray
    node_grad: np.ndarray

    def at(self, p: int) -> np.ndarray:
        """(m, 3) distinct gradients at pose p."""
        return self.grads[self.offsets[p]:self.offsets[p + 1]]


def to_world(grads: np.ndarray, right: bool) -> np.ndarray:
    """Finger-frame gradients (M, 3) in the world frame: the right finger's frame is the
    mirror image, x → −x and θ → −θ (plus a constant), so those two components flip."""
    if not right:
        return grads
    out = grads.copy()
    out[:, 0] *= -1.0
    out[:, 2] *= -1.0
    return out


def finger_frame_gradients(fm, packed, L: float, r_link: float, poses_f: np.ndarray,
                           cmd_nodes: np.ndarray, iters: int):
    """The kernel's outputs for finger-frame poses (P, 3) and an already packed object, one
    palm-admissible set: ``(feasible (P,), offsets (P + 1,), grads (finger frame),
    node_row (P, C))``; the palm is not tested."""
    d = fm.design
    types = np.array([1 if c == "P" else 0 for c in d.topology], dtype=np.int64)
    gvals = np.ascontiguousarray(np.stack(fm.grid.values))
    P, C = len(poses_f), len(cmd_nodes)
    feas, off, g, rows, _ = finger_gradient_sets(
        types, np.array(d.d), np.array(d.phi), gvals, fm.grid.weights, np.ascontiguousarray(fm.admissible[None]),
        np.array([fm.open_idx], dtype=np.int64), *packed, float(L), float(r_link),
        np.ascontiguousarray(poses_f, dtype=np.float64), np.arange(P, dtype=np.int64)[None],
        np.ascontiguousarray(cmd_nodes, dtype=np.int64), np.array([0, C], dtype=np.int64), int(iters))
    return feas, off, g, rows.reshape(P, C)


def finger_gradients(fm, shape, poses_world, constants: Constants, iters: int, right: bool,
                     cmd_nodes: np.ndarray | None = None) -> FingerGradients:
    """Exact ∂E_f/∂q of one finger at world poses, for every grid node as command.

    Parameters
    ----------
    fm : handopt.families.serial.fields.FingerModel
        A valid finger model.
    shape : handopt.objects.Shape
    poses_world : (P, 3) array
        Object poses (m, m, rad), anywhere (not only on a pose grid).
    constants : Constants
    iters : int
        Bisection steps per boundary edge (``resolution.boundary_iterations``).
    right : bool
        The right (mirrored) finger.
    cmd_nodes : (C,) int array or None
        Command nodes whose rows ``node_grad`` gives; every node when None.
    """
    poses_world = np.atleast_2d(np.asarray(poses_world, dtype=np.float64))
    if cmd_nodes is None:
        cmd_nodes = np.arange(fm.grid.n_nodes, dtype=np.int64)
    poses_f = finger_frame_poses(poses_world, fm.design.palm, right)
    feas, off, g, rows = finger_frame_gradients(fm, pack_shape(shape, mirror=right), shape.L, constants.r_link,
                                                poses_f, cmd_nodes, iters)
    on_palm = ~palm_clear(*pack_shape(shape), float(shape.L), constants.r_link, fm.design.palm,
                          np.ascontiguousarray(poses_world))
    if on_palm.any():
        feas = feas & ~on_palm
        rows = rows.copy()
        rows[on_palm] = -1
        keep = np.repeat(feas, np.diff(off))
        g = g[keep]
        off = np.concatenate([[0], np.cumsum(np.where(feas, np.diff(off), 0))]).astype(np.int64)
        remap = np.cumsum(keep) - 1
        rows = np.where(rows >= 0, remap[np.maximum(rows, 0)], -1) if len(remap) else np.full_like(rows, -1)
    return FingerGradients(feas, off, to_world(g, right), rows)


def wrenches(grads: np.ndarray, L: float, two_d: bool) -> np.ndarray:
    """Wrenches w = −(∂E/∂x, ∂E/∂y, (1/L)·∂E/∂θ) (N) of gradients (M, 3); (M, 2) with
    ``two_d`` (objects with continuous symmetry: no torque axis)."""
    g = np.asarray(grads, dtype=np.float64)
    if two_d:
        return -g[:, :2]
    return np.stack([-g[:, 0], -g[:, 1], -g[:, 2] / L], axis=1)
