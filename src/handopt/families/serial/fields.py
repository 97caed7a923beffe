"""Hand energy fields: both fingers' tables combined over the pose grid (docs/model.md §3)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handopt.config import Constants, Resolution
from handopt.families.serial.design import (
    FingerGrid,
    SerialDesign,
    finger_frame_poses,
    finger_grid,
    open_configuration,
    palm_admissible,
)
from handopt.families.serial.energy_tables import finger_energy_table
from handopt.families.serial.grids import PoseGrid
from handopt.families.serial.packing import pack_shape

__all__ = ["FingerModel", "finger_model", "HandField", "hand_field", "finger_tables"]


@dataclass(frozen=True)
class FingerModel:
    """Everything about one design's finger that does not depend on the object."""

    design: SerialDesign
    grid: FingerGrid
    admissible: np.ndarray  # (n_nodes,) bool
    open_idx: int  # -1 when no configuration is admissible

    @property
    def valid(self) -> bool:
        return self.open_idx >= 0


def finger_model(design: SerialDesign, constants: Constants, joint_samples: int) -> FingerModel:
    grid = finger_grid(design.topology, constants, joint_samples)
    adm = palm_admissible(design, grid.node_values(), constants)
    return FingerModel(design, grid, adm, open_configuration(design, grid, adm))


def finger_tables(fm: FingerModel, shape, poses_world: np.ndarray, cmd_nodes: np.ndarray,
                  constants: Constants, iters: int, right: bool) -> tuple[np.ndarray, np.ndarray]:
    """One finger's energy table over world poses (P, 3) for node indices (C,).

    Returns ``(E (P, C), feasible (P,))``; see :func:`finger_energy_table`.
    """
    d = fm.design
    packed = pack_shape(shape, mirror=right)
    types = np.array([1 if c == "P" else 0 for c in d.topology], dtype=np.int64)
    gvals = np.ascontiguousarray(np.stack(fm.grid.values))
    poses = np.ascontiguousarray(finger_frame_poses(poses_world, d.palm, right))
    return finger_energy_table(types, np.array(d.d), np.array(d.phi), gvals, fm.grid.weights,
                               fm.admissible, fm.open_idx, *packed, float(shape.L),
                               constants.r_link, d.palm, poses,
                               np.ascontiguousarray(cmd_nodes, dtype=np.int64), int(iters))


@dataclass
class HandField:
    """Hand energy for every sampled command over the pose grid.

    Attributes
    ----------
    E : (n_cmd, nx, ny, nt) float64
        E(c; q) = E_left + E_right (J); +inf at infeasible poses.
    feasible : (nx, ny, nt) bool
    commands : (n_cmd, 2) int64 flat node indices (left, right).
    E_left, E_right : (n_cmd, nx, ny, nt) the fingers' parts.
    """

    grid: PoseGrid
    E: np.ndarray
    feasible: np.ndarray
    commands: np.ndarray
    E_left: np.ndarray
    E_right: np.ndarray


def hand_field(fm: FingerModel, shape, grid: PoseGrid, commands: np.ndarray,
               constants: Constants, res: Resolution) -> HandField:
    """Energy of the hand for each command pair over the pose grid."""
    poses = grid.poses()
    nodes, inv = np.unique(commands.ravel(), return_inverse=True)
    inv = inv.reshape(commands.shape)
    EL, fL = finger_tables(fm, shape, poses, nodes, constants, res.boundary_iterations, right=False)
    ER, fR = finger_tables(fm, shape, poses, nodes, constants, res.boundary_iterations, right=True)
    feas = fL & fR
    shp = grid.shape
    el = EL[:, inv[:, 0]].T.reshape((-1,) + shp)
    er = ER[:, inv[:, 1]].T.reshape((-1,) + shp)
    feas3 = feas.reshape(shp)
    el = np.where(feas3, el, np.inf)
    er = np.where(feas3, er, np.inf)
    return HandField(grid, el + er, feas3, commands, el, er)


def settle(fm: FingerModel, shape, pose_world, command, constants: Constants, iters: int,
           right: bool) -> tuple[np.ndarray | None, float]:
    """Settled configuration and energy of one finger at one world pose.

    Parameters
    ----------
    pose_world : (3,) object pose (m, m, rad); command : (k,) joint set points.

    Returns
    -------
    (theta (k,) or None when infeasible, energy in J (inf when infeasible))
    """
    from handopt.families.serial.kernels.freeset import finger_sources

    d = fm.design
    packed = pack_shape(shape, mirror=right)
    types = np.array([1 if c == "P" else 0 for c in d.topology], dtype=np.int64)
    gvals = np.ascontiguousarray(np.stack(fm.grid.values))
    pose = finger_frame_poses(np.asarray(pose_world, float)[None], d.palm, right)[0]
    ok, src = finger_sources(types, np.array(d.d), np.array(d.phi), gvals, fm.admissible, fm.open_idx,
                             *packed, float(shape.L), constants.r_link, d.palm, pose, int(iters))
    if not ok:
        return None, float("inf")
    cost = np.abs(src - np.asarray(command, float)) @ fm.grid.weights
    i = int(np.argmin(cost))
    return src[i], float(cost[i])
