"""Finger energy tables shared across palm widths and the mirror finger (docs/model.md §10).

A finger's table depends on the palm only through its palm-admissible set (and θ_open);
the object-on-palm test is separate and cheap. Designs that differ only in palm width and
have the same admissible set therefore share one table in the finger frame: a palm change
is an x-shift of the pose grid. The right finger sees the mirrored object; when the
mirrored object is the object turned by an angle β on the θ grid, it shares the table too
(all of T1–T10 do). Every value equals the per-design computation up to rounding of the
pose coordinates (~1e-16 m).

:func:`iter_shared_hand_fields` gives the designs' fields (and, with ``with_sets``, their
wrench sets at every feasible test pose); :func:`shared_wrench_sets` gives the wrench
sets alone at chosen test poses (``wrench_sets: cageable``: the cageable ones, known once
the fields are caged). :func:`group_setup` is the bookkeeping both share.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from handopt.config import Constants, Resolution
from handopt.families.serial.fields import FingerModel, HandField
from handopt.families.serial.grids import PoseGrid
from handopt.families.serial.kernels.assemble import assemble_hand_energy
from handopt.families.serial.kernels.collide import open_clear, palm_clear
from handopt.families.serial.kernels.freeset import finger_energy_tables
from handopt.families.serial.kernels.gradients import finger_gradient_sets
from handopt.families.serial.packing import pack_shape
from handopt.families.serial.sharing import _key, _mirror_angle_cached, _unique_rows, mirror_angle  # noqa: F401
from handopt.families.serial.wrench_sets import PoseWrenches, _gather, _to_wrench, pose_indices_of_tests

__all__ = ["mirror_angle", "shared_hand_fields", "iter_shared_hand_fields", "shared_wrench_sets", "group_setup",
           "GroupSetup", "BISECT_ALL_ABOVE"]

#: With more distinct command nodes than this, locating every boundary point and using
#: them as sources of the transform is cheaper than testing each edge against each
#: command (measured on Model W groups at 8 and 12 samples per joint: 90 nodes favour
#: the tests by 20 %, 250 nodes favour locating every point by 15 %, 640 by 40 %).
BISECT_ALL_ABOVE = 128


def shared_hand_fields(fms: list[FingerModel], shape, grid: PoseGrid, commands: list[np.ndarray],
                       constants: Constants, res: Resolution) -> list[HandField]:
    """Hand fields of designs with one finger geometry and different palms (a list; see
    :func:`iter_shared_hand_fields`)."""
    return list(iter_shared_hand_fields(fms, shape, grid, commands, constants, res))


@dataclass
class GroupSetup:
    """What every kernel call of one finger geometry on one object needs: the designs'
    palm-admissible sets, command nodes, finger-frame poses and world feasibility."""

    n: int
    packed: tuple
    packed_m: tuple
    types: np.ndarray
    gvals: np.ndarray
    d: np.ndarray
    phi: np.ndarray
    sets: list          # design indices per admissible set
    set_of: dict        # design index → its set
    nodes: list         # per set, its distinct command nodes
    sides: dict         # "S" (table shared with the mirror finger) / "M" → [(design, right)]
    fposes: dict        # (design, right) → finger-frame poses (n, 3)
    feasible: list      # per design, world poses clear of the palm and both open fingers
    tidx: np.ndarray    # flat indices of the test poses
    adms: np.ndarray
    opens: np.ndarray
    C: np.ndarray
    cmd_off: np.ndarray
    all_nodes: np.ndarray


def group_setup(fms: list[FingerModel], shape, grid: PoseGrid, commands: list[np.ndarray],
                constants: Constants) -> GroupSetup:
    """The palm-independent bookkeeping of one finger geometry's designs on one object,
    shared by :func:`iter_shared_hand_fields` and :func:`shared_wrench_sets` (pass it to
    both when both run on the same designs)."""
    world = grid.poses()
    n = len(world)
    beta = _mirror_angle_cached(shape, grid.thetas, grid.period)
    packed = pack_shape(shape)
    packed_m = pack_shape(shape, mirror=True)
    d0 = fms[0].design
    types = np.array([1 if c == "P" else 0 for c in d0.topology], dtype=np.int64)
    gvals = np.ascontiguousarray(np.stack(fms[0].grid.values))
    period = grid.period if grid.period else 2 * math.pi
    # palms with one admissible set and open configuration share a table
    groups: dict = {}
    for i, fm in enumerate(fms):
        groups.setdefault((fm.admissible.tobytes(), fm.open_idx), []).append(i)
    sets = list(groups.values())
    nodes = [np.unique(np.concatenate([commands[i].ravel() for i in idx])) for idx in sets]

    def finger_poses(i, right):
        p = fms[i].design.palm
        q = world.copy()
        if right:
            q[:, 0] = -world[:, 0] + p / 2
            q[:, 2] = -world[:, 2]
            if beta is not None:  # the mirrored object at −θ is the object at −θ + β
                q[:, 2] = np.mod(q[:, 2] + beta, period) if grid.period else 0.0
        else:
            q[:, 0] += p / 2
        # x + p/2 to the picometre: palms that share a table (and a design alone) then
        # evaluate the very same floats, not ones an ulp apart, which would move boundary
        # points within their tolerance (2**-iters of a cell).
        q[:, 0] = np.round(q[:, 0] / 1e-12) * 1e-12
        return q

    # A world pose is feasible for design i when the object keeps off the palm and off
    # both open fingers; tables are computed only there (elsewhere E = +inf anyway).
    nodes_v = [fm.grid.node_values() for fm in fms]
    sides = {"S": [(i, r) for i in range(len(fms)) for r in ((False, True) if beta is not None else (False,))]}
    if beta is None:
        sides["M"] = [(i, True) for i in range(len(fms))]
    side_of = {w: tag for tag, ws in sides.items() for w in ws}
    fposes = {w: finger_poses(*w) for w in side_of}
    d, phi = np.array(d0.d), np.array(d0.phi)
    feasible = []
    for i, fm in enumerate(fms):
        ok = palm_clear(*packed, float(shape.L), constants.r_link, fm.design.palm, np.ascontiguousarray(world))
        for r in (False, True):
            pk = packed_m if side_of[(i, r)] == "M" else packed
            ok &= open_clear(types, d, phi, np.ascontiguousarray(nodes_v[i][fm.open_idx]),
                             *pk, float(shape.L), constants.r_link, np.ascontiguousarray(fposes[(i, r)]))
        feasible.append(ok)
    C = np.array([len(v) for v in nodes])
    set_of = {i: g for g, idx in enumerate(sets) for i in idx}
    return GroupSetup(n, packed, packed_m, types, gvals, d, phi, sets, set_of, nodes, sides, fposes, feasible,
                      pose_indices_of_tests(grid), np.stack([fms[idx[0]].admissible for idx in sets]),
                      np.array([fms[idx[0]].open_idx for idx in sets], dtype=np.int64), C,
                      np.concatenate([[0], np.cumsum(C)]).astype(np.int64), np.concatenate(nodes).astype(np.int64))


def _merged_poses(sh: GroupSetup, wants: list) -> tuple[np.ndarray, np.ndarray]:
    """(inverse (len(wants)·n,), merged poses) of one side's finger-frame poses: palms
    that share a table share their poses."""
    both = np.concatenate([sh.fposes[w] for w in wants])
    first, inv = _unique_rows(_key(both))
    return inv, np.ascontiguousarray(both[first])


def _gradient_sets(sh: GroupSetup, fms, shape, constants, res, tag, allp, test):
    """The wrench-set kernel on one side's merged poses ``allp``, at the rows ``test``
    (sets, poses) bool. Returns (kernel outputs or None, row maps, row counts, each set's
    first row, each set's first node-row block entry)."""
    rm_set, Rs = _rows(test)
    gout = None
    if Rs.any():
        gout = finger_gradient_sets(
            sh.types, sh.d, sh.phi, sh.gvals, fms[0].grid.weights, sh.adms, sh.opens,
            *(sh.packed if tag == "S" else sh.packed_m), float(shape.L), float(constants.r_link), allp, rm_set,
            sh.all_nodes, sh.cmd_off, int(res.boundary_iterations))
    return gout, rm_set, Rs, np.concatenate([[0], np.cumsum(Rs)]), np.concatenate([[0], np.cumsum(Rs * sh.C)])


def _at_tests(sh: GroupSetup, grad, g: int, ut: np.ndarray) -> tuple:
    """One (design, side)'s part of :func:`_gradient_sets`' outputs ``grad`` at its test
    poses, whose merged-pose indices are ``ut``: (kernel outputs, rows there, the set's
    row numbers, the set's node-row block or None)."""
    gout, rm_set, Rs, set_off, gblk = grad
    block = gout[3][gblk[g]:gblk[g + 1]].reshape(Rs[g], sh.C[g]) if Rs[g] else None
    return gout, set_off[g] + rm_set[g, ut], rm_set[g, ut], block


def _pose_wrenches(sh: GroupSetup, at_tests: dict, i: int, cm: np.ndarray, fe_t: np.ndarray,
                   shape) -> PoseWrenches:
    """Design i's :class:`PoseWrenches` from the kernel outputs ``at_tests`` of its two
    sides, at the test poses ``fe_t`` (T,) (the others get empty sets)."""
    T = len(sh.tidx)
    D = 2 if shape.symmetry_order == 0 else 3
    parts_ = []
    for side, r in ((0, False), (1, True)):
        nd = sh.nodes[sh.set_of[i]]
        col = np.searchsorted(nd, cm[:, side])
        got = at_tests.get((i, r))
        if got is None or got[0] is None or not fe_t.any():
            parts_ += [np.zeros((0, D)), np.zeros(T + 1, np.int64), np.full((T, len(cm)), -1)]
            continue
        gout, slots, rrows, block = got
        gr, off, rows = _gather(gout[2], gout[1], block[rrows[fe_t]][:, col], slots[fe_t], fe_t, T)
        parts_ += [_to_wrench(gr, r, float(shape.L), D), off, rows]
    return PoseWrenches(*parts_)


def iter_shared_hand_fields(fms: list[FingerModel], shape, grid: PoseGrid, commands: list[np.ndarray],
                            constants: Constants, res: Resolution, parts: bool = True, with_sets: bool = False,
                            setup: GroupSetup | None = None):
    """Hand fields of designs with one finger geometry and different palms, one at a time.

    Parameters
    ----------
    fms : finger models (same topology, d, φ; any palms), all valid.
    commands : per design, (C_i, 2) flat node indices (left, right).

    parts : bool
        Keep the fingers' parts ``E_left``/``E_right`` (False: they are None, which
        saves two thirds of the memory when only E is scored).
    with_sets : bool
        Also the fingers' wrench sets at the test poses: yield ``(field, PoseWrenches)``
        (:mod:`handopt.families.serial.wrench_sets`). Their kernel computes every node's
        energy at those poses, so the table kernel skips them.
    setup : :func:`group_setup` of the same arguments (computed here when None).

    Yields
    ------
    One :class:`HandField` per design, as :func:`handopt.families.serial.fields.hand_field` gives.
    """
    sh = setup or group_setup(fms, shape, grid, commands, constants)
    n, sets, set_of, C, tidx = sh.n, sh.sets, sh.set_of, sh.C, sh.tidx
    # one kernel call per object side: every set's poses, collisions and boundary points
    # shared. With ``sets``, the feasible test poses are the wrench-set kernel's (which has
    # every node's energy there), the others the table kernel's.
    tmask = np.zeros(n, bool)
    if with_sets:
        tmask[tidx] = True
    empty = np.full((1, 1), np.inf)
    lookup = {}
    at_tests = {}  # (design, right) → (kernel outputs, its test poses' rows there)
    for tag, wants in sh.sides.items():
        inv, allp = _merged_poses(sh, wants)
        need = np.zeros((len(sets), len(allp)), bool)
        test = np.zeros((len(sets), len(allp)), bool)
        for b, (i, _) in enumerate(wants):
            u = inv[b * n:(b + 1) * n]
            need[set_of[i], u[sh.feasible[i]]] = True
            test[set_of[i], u[sh.feasible[i] & tmask]] = True
        rm_tab, R = _rows(need & ~test)
        out_off = np.concatenate([[0], np.cumsum(R * C)]).astype(np.int64)
        bisect_all = max(C) > BISECT_ALL_ABOVE
        E, feas = finger_energy_tables(
            sh.types, sh.d, sh.phi, sh.gvals, fms[0].grid.weights, sh.adms, sh.opens,
            *(sh.packed if tag == "S" else sh.packed_m), float(shape.L), constants.r_link, -1.0, allp, rm_tab,
            sh.all_nodes, sh.cmd_off, out_off, int(res.boundary_iterations), bisect_all)
        feas_off = np.concatenate([[0], np.cumsum(R)])
        grad = _gradient_sets(sh, fms, shape, constants, res, tag, allp, test)
        gout, rm_set, Rs, set_off, gblk = grad
        for b, (i, r) in enumerate(wants):
            g = set_of[i]
            if R[g] + Rs[g] == 0:
                lookup[(i, r)] = (None, None, None, np.zeros(n, bool), sh.nodes[g])
                continue
            Et = E[out_off[g]:out_off[g + 1]].reshape(R[g], C[g])
            Es = empty
            fg = feas[feas_off[g]:feas_off[g + 1]]
            if Rs[g]:
                Es = gout[4][gblk[g]:gblk[g + 1]].reshape(Rs[g], C[g])
                fg = np.concatenate([fg, gout[0][set_off[g]:set_off[g + 1]]])
            u = inv[b * n:(b + 1) * n]
            rows = np.where(test[g, u], R[g] + rm_set[g, u], rm_tab[g, u])
            rows = np.where(sh.feasible[i], rows, 0)
            lookup[(i, r)] = (Et, Es, rows, fg[rows] & sh.feasible[i], sh.nodes[g])
            if with_sets:
                at_tests[(i, r)] = _at_tests(sh, grad, g, u[tidx])
    shp = grid.shape
    for i, fm in enumerate(fms):
        cm = commands[i]
        fe = lookup[(i, False)][3] & lookup[(i, True)][3]
        args = []
        for side, r in ((0, False), (1, True)):
            Et, Es, rows, _, nd = lookup[(i, r)]
            if Et is None:  # no feasible pose at all: fe is all False
                args += [empty, empty, np.zeros(n, np.int64), np.zeros(len(cm), np.int64)]
            else:
                args += [Et, Es, rows.astype(np.int64), np.searchsorted(nd, cm[:, side]).astype(np.int64)]
        el, er, E = assemble_hand_energy(*args, fe, parts)
        field = HandField(grid, E.reshape((-1,) + shp), fe.reshape(shp), cm,
                          el.reshape((-1,) + shp) if parts else None, er.reshape((-1,) + shp) if parts else None)
        if not with_sets:
            yield field
            continue
        yield field, _pose_wrenches(sh, at_tests, i, cm, fe[tidx], shape)


def shared_wrench_sets(fms: list[FingerModel], shape, grid: PoseGrid, commands: list[np.ndarray],
                       constants: Constants, res: Resolution, wanted: list[np.ndarray],
                       setup: GroupSetup | None = None) -> list[PoseWrenches]:
    """The fingers' wrench sets of designs with one finger geometry, only at some test poses.

    As the ``with_sets`` part of :func:`iter_shared_hand_fields` (the same kernel, shared
    across palms and the mirror finger), without the energy tables.

    Parameters
    ----------
    wanted : per design, (T,) bool over the test poses (C order, as
        :func:`~handopt.families.serial.wrench_sets.pose_indices_of_tests`): where its
        wrench sets are computed; elsewhere they are empty.
    """
    sh = setup or group_setup(fms, shape, grid, commands, constants)
    n, sets, set_of, tidx = sh.n, sh.sets, sh.set_of, sh.tidx
    at_tests = {}
    kfeas = {}  # (design, right) → the kernel's open-clear test at the design's test poses
    for tag, wants in sh.sides.items():
        inv, allp = _merged_poses(sh, wants)
        test = np.zeros((len(sets), len(allp)), bool)
        for b, (i, _) in enumerate(wants):
            u = inv[b * n:(b + 1) * n][tidx]
            test[set_of[i], u[sh.feasible[i][tidx] & wanted[i]]] = True
        grad = _gradient_sets(sh, fms, shape, constants, res, tag, allp, test)
        for b, (i, r) in enumerate(wants):
            gout, slots, rrows, block = at_tests[(i, r)] = _at_tests(sh, grad, set_of[i], inv[b * n:(b + 1) * n][tidx])
            kfeas[(i, r)] = (rrows >= 0) & (gout[0][np.maximum(slots, 0)] if gout is not None else False)
    return [_pose_wrenches(sh, at_tests, i, commands[i], kfeas[(i, False)] & kfeas[(i, True)], shape)
            for i in range(len(fms))]


def _rows(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row maps (G, P) int64 (each set's True columns numbered 0, 1, …; −1 elsewhere) and
    the row counts (G,)."""
    rm = np.full(mask.shape, -1, dtype=np.int64)
    for g in range(mask.shape[0]):
        rm[g, mask[g]] = np.arange(int(mask[g].sum()))
    return rm, mask.sum(axis=1)
