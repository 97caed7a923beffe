"""One serial design's energy maps on one object, for motion, plans and their figures.

:func:`design_maps` computes E_c over the pose grid for the design's sampled commands
(docs/model.md §4), optionally followed by extra command pairs (a command given on the
command line), and keeps what ``simulate``, ``plan`` and the motion figures need: the
walks (:mod:`handopt.families.serial.motion`) and the manipulation graph
(:mod:`handopt.families.serial.manipulation`) of the sampled commands.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from handopt.config import Constants, Resolution
from handopt.families.serial.design import SerialDesign
from handopt.families.serial.fields import FingerModel, HandField, finger_model
from handopt.families.serial.grids import PoseGrid, design_commands, pose_grid
from handopt.families.serial.manipulation import ManipulationGraph, manipulation_graph, power_grasps
from handopt.families.serial.motion import Walk, quasi_static_walk
from handopt.families.serial.tables import iter_shared_hand_fields

__all__ = ["DesignMaps", "design_maps"]


@dataclass
class DesignMaps:
    """Energy maps of one (design, object) over the standard pose grid.

    Attributes
    ----------
    design : SerialDesign
    shape : handopt.objects.Shape
    finger : FingerModel
    field : HandField
        E for ``commands`` (C, nx, ny, nt), J, +inf at infeasible poses (no fingers' parts).
    commands : (C, 2) int64
        Flat node indices (left, right): the ``n_sampled`` sampled commands (the last two
        of them all-open and all-closed), then any extra pairs.
    n_sampled : int
    constants : Constants
    eps_move : float
        Least energy drop of a quasi-static step (J).
    """

    design: SerialDesign
    shape: object
    finger: FingerModel
    field: HandField
    commands: np.ndarray
    n_sampled: int
    constants: Constants
    eps_move: float
    _graph: ManipulationGraph | None = field(default=None, repr=False)

    @property
    def grid(self) -> PoseGrid:
        return self.field.grid

    @property
    def open_row(self) -> int:
        """Row of the all-open command."""
        return self.n_sampled - 2

    def walk(self, row: int, start: int) -> Walk:
        """The quasi-static walk under command ``row`` from flat grid pose ``start``."""
        return quasi_static_walk(self.field.E[row], start, self.eps_move)

    def graph(self) -> ManipulationGraph:
        """The manipulation graph of the sampled commands (computed once)."""
        if self._graph is None:
            E = self.field.E[:self.n_sampled]
            self._graph = manipulation_graph(E, self.field.feasible, self.grid, self.power_of,
                                             self.constants.eps_cage, self.eps_move)
        return self._graph

    def power_of(self, poses) -> np.ndarray:
        """Whether each rest pose (flat indices) is a power grasp (docs/model.md §11)."""
        return power_grasps(self.shape, self.design.palm, self.constants.r_link, self.grid, poses)

    def command_values(self, row: int) -> dict:
        """The joint set points of command ``row``: ``{"left": [...], "right": [...]}`` (SI)."""
        g = self.finger.grid
        out = {}
        for side, node in zip(("left", "right"), self.commands[row]):
            idx = np.unravel_index(int(node), g.shape)
            out[side] = [float(g.values[j][i]) for j, i in enumerate(idx)]
        return out


def design_maps(design: SerialDesign, shape, res: Resolution, constants: Constants, seed: int, design_id: str,
                eps_move: float, extra: np.ndarray | None = None) -> DesignMaps | None:
    """The energy maps of ``design`` on ``shape``; None for a design with no admissible
    configuration.

    ``extra`` (k, 2) are further command pairs (flat node indices) appended after the
    sampled ones; the graph uses the sampled ones only.
    """
    fm = finger_model(design, constants, res.joint_samples)
    if not fm.valid:
        return None
    grid = pose_grid(res, shape.symmetry_order)
    sampled = design_commands(fm, res, seed, design_id)
    cmds = sampled if extra is None or not len(extra) else np.vstack([sampled, np.asarray(extra, np.int64)])
    field_ = next(iter_shared_hand_fields([fm], shape, grid, [cmds], constants, res, parts=False))
    return DesignMaps(design, shape, fm, field_, cmds, len(sampled), constants, float(eps_move))
