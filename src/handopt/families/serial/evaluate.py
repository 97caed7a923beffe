"""Evaluate serial designs against objects (the library's public entry points)."""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from handopt.config import Constants, Resolution
from handopt.families.serial.caging import escape_barrier
from handopt.families.serial.design import SerialDesign
from handopt.families.serial.fields import (
    FingerModel,
    HandField,
    finger_model,
)
from handopt.families.serial.grids import PoseGrid, design_commands, pose_grid
from handopt.families.serial.kernels.motion import caged_and_rest_states
from handopt.families.serial.kernels.scoring import caged_at
from handopt.families.serial.manipulation import (
    MANIPULATION_METRICS,
    manipulation_graph,
    manipulation_scores,
    power_grasps,
)
from handopt.families.serial.metrics import METRICS
from handopt.families.serial.scoring import cageable_scores, field_scores
from handopt.families.serial.tables import group_setup, iter_shared_hand_fields, shared_wrench_sets
from handopt.families.serial.wrench import wrench_field
from handopt.families.serial.wrench_sets import PoseWrenches, pose_indices_of_tests

__all__ = ["Evaluation", "SerialGroup", "evaluate_serial", "evaluate_serial_group", "prepare_serial_group",
           "field_for", "invalid_scores", "METRICS", "MANIPULATION_METRICS"]


@dataclass
class Evaluation:
    """Full intermediate state of one evaluation (for inspect, plots and tests)."""

    finger: FingerModel
    field: HandField
    W: np.ndarray  # (C, nx, ny, nt, D) the sampled pairs' wrenches
    B: np.ndarray  # (C, nx, ny, nt)
    caged: np.ndarray  # (C, nx, ny, nt) bool
    sets: PoseWrenches  # the fingers' wrench sets over every node, at the test poses


def _complete(fm: FingerModel, field: HandField, sets: PoseWrenches, shape, constants: Constants,
              res: Resolution) -> Evaluation:
    W = wrench_field(fm, shape, field.grid, field.commands, field.feasible, constants, res)
    B = escape_barrier(field.E, field.feasible)
    with np.errstate(invalid="ignore"):
        caged = field.feasible[None] & (B - field.E >= constants.eps_cage)
    return Evaluation(fm, field, W, B, caged, sets)


def field_for(design: SerialDesign, shape, res: Resolution, constants: Constants,
              seed: int, design_id: str, grid: PoseGrid | None = None,
              commands: np.ndarray | None = None) -> Evaluation | None:
    """Energies, wrenches and cage status for every command over the pose grid.

    Returns None for a design with no admissible configuration.
    """
    fm = finger_model(design, constants, res.joint_samples)
    if not fm.valid:
        return None
    grid = grid if grid is not None else pose_grid(res, shape.symmetry_order)
    commands = commands if commands is not None else design_commands(fm, res, seed, design_id)
    field, sets = next(iter_shared_hand_fields([fm], shape, grid, [commands], constants, res, with_sets=True))
    return _complete(fm, field, sets, shape, constants, res)


def invalid_scores() -> dict:
    """The metrics of a design with no admissible configuration: every score 0."""
    out = {m: 0.0 for m in METRICS + MANIPULATION_METRICS}
    out["valid"] = False
    return out


def _cage_and_graph(field: HandField, constants: Constants, power_of, with_graph: bool = True):
    """The caged flags (C, T) at the test poses and the manipulation graph's metrics of
    one field (``power_of``: see :func:`manipulation_graph`): one escape-barrier flood per
    command serves the caging and the rest states. Without ``with_graph``
    (``resolution.manipulation: false``) the floods cage only and the graph's metrics are
    NaN."""
    E = np.ascontiguousarray(field.E, dtype=np.float64)
    C, nx, ny, nt = E.shape
    flat, feas, tidx = E.reshape(C, -1), np.ascontiguousarray(field.feasible.ravel()), pose_indices_of_tests(field.grid)
    if not with_graph:
        return caged_at(flat, feas, nx, ny, nt, tidx, float(constants.eps_cage)), dict.fromkeys(
            MANIPULATION_METRICS, np.nan)
    caged, cmd, pose = caged_and_rest_states(flat, feas, nx, ny, nt, tidx, float(constants.eps_cage),
                                             float(constants.eps_move))
    graph = manipulation_graph(E, field.feasible, field.grid, power_of, constants.eps_cage, constants.eps_move,
                               (cmd, pose))
    return caged, manipulation_scores(graph)


def _field_scores(field: HandField, sets: PoseWrenches, constants: Constants, power_of, with_graph: bool) -> dict:
    """The metrics of one field (equal to :func:`handopt.testing.slow_scores.slow_scores`
    of the complete :class:`Evaluation` to 1e-12, tests/test_fastscore.py), the
    manipulation graph's (``power_of``: see :func:`manipulation_graph`; NaN without
    ``with_graph``), and ``valid``."""
    caged, graph = _cage_and_graph(field, constants, power_of, with_graph)
    out = field_scores(field.E, field.feasible, field.grid, sets, constants.eps_cage, caged)
    out.update(graph)
    out["valid"] = True
    return out


def _cageable_group(fms, live, shape, grid, cmds, constants, res, power_of) -> list[dict]:
    """The metrics of the valid designs ``live`` with wrench sets only at their cageable
    test poses (``wrench_sets: cageable``): the fields first, then one wrench-set kernel
    call where some sampled command cages the object."""
    group = [fms[i] for i in live]
    setup = group_setup(group, shape, grid, cmds, constants)
    fields = iter_shared_hand_fields(group, shape, grid, cmds, constants, res, parts=False, setup=setup)
    kept = []
    for i, field in zip(live, fields):
        caged, graph = _cage_and_graph(field, constants, power_of(fms[i].design.palm), res.manipulation)
        kept.append((caged, field.feasible.ravel()[setup.tidx], graph))
    sets = shared_wrench_sets(group, shape, grid, cmds, constants, res, [caged.any(axis=0) for caged, _, _ in kept],
                              setup)
    out = []
    for (caged, feas_t, graph), ws in zip(kept, sets):
        row = cageable_scores(feas_t, ws, caged)
        row.update(graph)
        row["valid"] = True
        out.append(row)
    return out


def evaluate_serial(design: SerialDesign, shape, res: Resolution | None = None,
                    constants: Constants | None = None, seed: int = 0,
                    design_id: str = "") -> dict:
    """Metrics of ``design`` on ``shape`` (docs/model.md §6) plus ``valid`` and ``eval_seconds``.

    Parameters
    ----------
    design : SerialDesign
    shape : handopt.objects.Shape
    res, constants : discretisation and constants (defaults when None).
    seed, design_id : seed the command sample (docs/model.md §4).
    """
    res = res or Resolution()
    constants = constants or Constants()
    # the sweep's path with a group of one: mirror-finger sharing, tables only at
    # feasible poses (field_for, for inspection and figures, keeps the fingers' parts)
    return evaluate_serial_group([design], shape, res, constants, seed, [design_id])[0]


@dataclass(frozen=True)
class SerialGroup:
    """The object-independent part of a group's evaluation: per design its finger model
    and its sampled commands ((C, 2) node indices; None for an invalid design)."""

    fingers: tuple
    commands: tuple


def prepare_serial_group(designs: list[SerialDesign], res: Resolution, constants: Constants,
                         seed: int, design_ids: list[str]) -> SerialGroup:
    """What :func:`evaluate_serial_group` needs before the object: computed once for a
    sweep task, which scores the group on every object."""
    fms = [finger_model(d, constants, res.joint_samples) for d in designs]
    return SerialGroup(tuple(fms), tuple(design_commands(fm, res, seed, i) if fm.valid else None
                                         for fm, i in zip(fms, design_ids)))


def evaluate_serial_group(designs: list[SerialDesign], shape, res: Resolution, constants: Constants,
                          seed: int, design_ids: list[str], prepared: SerialGroup | None = None) -> list[dict]:
    """:func:`evaluate_serial` for designs that share one finger geometry (any palms).

    The finger energy tables are computed once for the group (shared across palm widths
    and the mirror finger, see :mod:`handopt.families.serial.tables`); ``eval_seconds`` splits the
    shared time evenly. ``prepared`` is :func:`prepare_serial_group` of the same
    arguments (computed here when None; its time is then part of ``eval_seconds``).
    """
    t0 = time.perf_counter()
    prep = prepared if prepared is not None else prepare_serial_group(designs, res, constants, seed, design_ids)
    fms = prep.fingers
    live = [i for i, fm in enumerate(fms) if fm.valid]
    results: list = [None] * len(designs)
    for i in range(len(designs)):
        if i not in live:
            results[i] = invalid_scores()
    if live:
        grid = pose_grid(res, shape.symmetry_order)
        cmds = [prep.commands[i] for i in live]
        power_of = lambda palm: lambda p: power_grasps(shape, palm, constants.r_link, grid, p)  # noqa: E731
        if res.wrench_sets == "cageable":
            for i, row in zip(live, _cageable_group(fms, live, shape, grid, cmds, constants, res, power_of)):
                results[i] = row
        else:
            both = iter_shared_hand_fields([fms[i] for i in live], shape, grid, cmds, constants, res, parts=False,
                                           with_sets=True)
            for i, (field, ws) in zip(live, both):
                results[i] = _field_scores(field, ws, constants, power_of(fms[i].design.palm), res.manipulation)
    share = (time.perf_counter() - t0) / max(len(designs), 1)
    for r in results:
        r["eval_seconds"] = share
    return results
