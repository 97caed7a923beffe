"""Evaluate one serial design against one object (the library's public entry point)."""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .hands.serial import Constants, SerialDesign
from .metrics.caging import escape_barrier
from .metrics.manipulability import METRICS, aggregate, pose_scores
from .model.grids import PoseGrid, Resolution, command_seed, pose_grid, sample_commands
from .model.hand import FingerModel, HandField, finger_model, hand_field
from .model.wrench import wrench_field

__all__ = ["Evaluation", "evaluate_serial", "field_for", "METRICS"]


@dataclass
class Evaluation:
    """Full intermediate state of one evaluation (for inspect, plots and tests)."""

    finger: FingerModel
    field: HandField
    W: np.ndarray  # (C, nx, ny, nt, D)
    B: np.ndarray  # (C, nx, ny, nt)
    caged: np.ndarray  # (C, nx, ny, nt) bool


def field_for(design: SerialDesign, shape, res: Resolution, constants: Constants,
              seed: int, design_id: str, grid: PoseGrid | None = None,
              commands: np.ndarray | None = None) -> Evaluation | None:
    """Energies, wrenches and cage status for every command over the pose grid.

    Returns None for a design with no admissible configuration.
    """
    fm = finger_model(design, constants, res.joint_samples)
    if not fm.valid:
        return None
    if grid is None:
        grid = pose_grid(res, shape.symmetry_order)
    if commands is None:
        commands = sample_commands(fm.grid.is_prismatic, res.joint_samples, res.commands,
                                   res.symmetric_fraction, command_seed(seed, design_id))
    field = hand_field(fm, shape, grid, commands, constants, res)
    W = wrench_field(field.E, field.feasible, grid.steps, float(shape.L), shape.symmetry_order == 0)
    B = escape_barrier(field.E, field.feasible)
    with np.errstate(invalid="ignore"):
        caged = field.feasible[None] & (B - field.E >= constants.eps_cage)
    return Evaluation(fm, field, W, B, caged)


def evaluate_serial(design: SerialDesign, shape, res: Resolution | None = None,
                    constants: Constants | None = None, seed: int = 0,
                    design_id: str = "") -> dict:
    """Metrics of ``design`` on ``shape`` (DESIGN.md §6) plus ``valid`` and ``eval_seconds``.

    Parameters
    ----------
    design : SerialDesign
    shape : handopt.objects.Shape
    res, constants : discretisation and constants (defaults when None).
    seed, design_id : seed the command sample (DESIGN.md §4).
    """
    t0 = time.perf_counter()
    res = res or Resolution()
    constants = constants or Constants()
    ev = field_for(design, shape, res, constants, seed, design_id)
    if ev is None:
        out = {m: 0.0 for m in METRICS}
        out.update(valid=False, eval_seconds=time.perf_counter() - t0)
        return out
    grid = ev.field.grid
    per_pose = []
    ii, jj = np.nonzero(grid.test)
    for i, j in zip(ii, jj):
        for t in range(len(grid.thetas)):
            per_pose.append(pose_scores(ev.W[:, i, j, t], ev.caged[:, i, j, t], bool(ev.field.feasible[i, j, t])))
    out = aggregate(per_pose)
    out.update(valid=True, eval_seconds=time.perf_counter() - t0)
    return out
