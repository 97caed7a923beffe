"""Both fingers' exact wrench sets at the test poses, for designs sharing a finger (§4, §6).

At each test pose q, finger f's wrench set W_f(q) is {w_f(c; q) : every grid node c}
(:mod:`handopt.families.serial.gradients`), and a sampled command pair's wrench is
w_L(c_L; q) + w_R(c_R; q). As for the energy tables (:mod:`handopt.families.serial.tables`),
designs that differ only in palm width and have one palm-admissible set share the
kernel's work in the finger frame (a palm change is an x-shift of the poses), and the
right finger shares the left one's when the mirrored object is the object turned by β.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from handopt.config import Constants, Resolution
from handopt.families.serial.kernels.gradients import finger_gradient_sets
from handopt.families.serial.grids import PoseGrid
from handopt.families.serial.packing import pack_shape
from handopt.families.serial.sharing import _key, _mirror_angle_cached, _unique_rows

__all__ = ["PoseWrenches", "finger_wrench_sets", "pose_indices_of_tests"]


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


def finger_wrench_sets(fms: list, shape, grid: PoseGrid, commands: list, feasible: list,
                     constants: Constants, res: Resolution) -> list[PoseWrenches]:
    """Wrench sets at the test poses of designs with one finger geometry (any palms).

    Parameters
    ----------
    fms : valid finger models of one topology, d and φ.
    commands : per design, (C_i, 2) int64 sampled node pairs (left, right).
    feasible : per design, (nx, ny, nt) bool hand feasibility (the energy field's).

    Returns
    -------
    One :class:`PoseWrenches` per design.
    """
    tidx = pose_indices_of_tests(grid)
    world = grid.poses()[tidx]
    T = len(world)
    D = 2 if shape.symmetry_order == 0 else 3
    L = float(shape.L)
    beta = _mirror_angle_cached(shape, grid.thetas, grid.period)
    period = grid.period if grid.period else 2 * math.pi
    packed = {"S": pack_shape(shape), "M": pack_shape(shape, mirror=True)}

    def finger_poses(palm, right):
        q = world.copy()
        if right:
            q[:, 0] = -world[:, 0] + palm / 2
            q[:, 2] = -world[:, 2]
            if beta is not None:
                q[:, 2] = np.mod(q[:, 2] + beta, period) if grid.period else 0.0
        else:
            q[:, 0] += palm / 2
        q[:, 0] = np.round(q[:, 0] / 1e-12) * 1e-12  # as the tables do: shared poses are the same floats
        return q

    feas_t = [np.asarray(f).ravel()[tidx] for f in feasible]
    groups: dict = {}
    for i, fm in enumerate(fms):
        groups.setdefault((fm.admissible.tobytes(), fm.open_idx), []).append(i)
    sets = list(groups.values())
    set_of = {i: g for g, idx in enumerate(sets) for i in idx}
    nodes = [np.unique(np.concatenate([commands[i].ravel() for i in idx])) for idx in sets]
    cmd_off = np.concatenate([[0], np.cumsum([len(v) for v in nodes])]).astype(np.int64)
    d0 = fms[0].design
    types = np.array([1 if c == "P" else 0 for c in d0.topology], dtype=np.int64)
    gvals = np.ascontiguousarray(np.stack(fms[0].grid.values))
    adms = np.ascontiguousarray(np.stack([fms[idx[0]].admissible for idx in sets]))
    opens = np.array([fms[idx[0]].open_idx for idx in sets], dtype=np.int64)
    per: dict = {}  # (design, right) → (grads, offsets, rows) over its T test poses
    wants = {"S": [(i, False) for i in range(len(fms))], "M": []}
    wants["S" if beta is not None else "M"] += [(i, True) for i in range(len(fms))]
    for tag, ws in wants.items():
        if not ws:
            continue
        fp = [finger_poses(fms[i].design.palm, r)[feas_t[i]] for i, r in ws]
        allp = np.concatenate(fp)
        if len(allp) == 0:
            for i, r in ws:
                per[(i, r)] = (np.empty((0, 3)), np.zeros(T + 1, np.int64), np.full((T, len(nodes[set_of[i]])), -1))
            continue
        first, inv = _unique_rows(_key(allp))
        rowmap = np.full((len(sets), len(first)), -1, dtype=np.int64)
        start = 0
        spans = []
        for (i, _), q in zip(ws, fp):
            spans.append(inv[start:start + len(q)])
            rowmap[set_of[i], spans[-1]] = 0
            start += len(q)
        for g in range(len(sets)):
            hit = rowmap[g] >= 0
            rowmap[g, hit] = np.arange(hit.sum())
        R = (rowmap >= 0).sum(axis=1)
        row_off = np.concatenate([[0], np.cumsum(R)])
        out_off = np.concatenate([[0], np.cumsum(R * np.diff(cmd_off))])
        _, off, g_all, node_row, _ = finger_gradient_sets(
            types, np.array(d0.d), np.array(d0.phi), gvals, fms[0].grid.weights, adms, opens, *packed[tag], L,
            float(constants.r_link), np.ascontiguousarray(allp[first]), rowmap, np.concatenate(nodes).astype(np.int64),
            cmd_off, int(res.boundary_iterations))
        for (i, r), u in zip(ws, spans):
            g = set_of[i]
            block = node_row[out_off[g]:out_off[g + 1]].reshape(R[g], -1)
            rows = rowmap[g, u]
            per[(i, r)] = _gather(g_all, off, block[rows], row_off[g] + rows, feas_t[i], T)
    out = []
    for i, fm in enumerate(fms):
        cm = commands[i]
        parts = []
        for side, r in ((0, False), (1, True)):
            g, off, rows = per[(i, r)]
            col = np.searchsorted(nodes[set_of[i]], cm[:, side])
            parts += [_to_wrench(g, r, L, D), off, rows[:, col]]
        out.append(PoseWrenches(*parts))
    return out


def _gather(g, off, rows, slots, feas, T):
    """One design's rows of the kernel's outputs, renumbered: its feasible test poses are
    the kernel's rows ``slots``, whose node rows are ``rows`` (n, C). Returns (grads
    (M, 3), offsets (T + 1,), rows (T, C))."""
    counts = np.zeros(T, np.int64)
    counts[feas] = off[slots + 1] - off[slots]
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    src = np.concatenate([np.arange(off[a], off[a + 1]) for a in slots]) if len(slots) else np.empty(0, np.int64)
    R = np.full((T, rows.shape[1]), -1, dtype=np.int64)
    shift = offsets[:-1][feas] - off[slots]  # new row = old row + shift, per pose
    R[feas] = np.where(rows >= 0, rows + shift[:, None], -1)
    return g[src], offsets, R
