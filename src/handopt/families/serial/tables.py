"""Finger energy tables shared across palm widths and the mirror finger (docs/model.md §10).

A finger's table depends on the palm only through its palm-admissible set (and θ_open);
the object-on-palm test is separate and cheap. Designs that differ only in palm width and
have the same admissible set therefore share one table in the finger frame: a palm change
is an x-shift of the pose grid. The right finger sees the mirrored object; when the
mirrored object is the object turned by an angle β on the θ grid, it shares the table too
(all of T1–T10 do). Every value equals the per-design computation up to rounding of the
pose coordinates (~1e-16 m).
"""
from __future__ import annotations

import math

import numpy as np

from handopt.config import Constants, Resolution
from handopt.families.serial.fields import FingerModel, HandField
from handopt.families.serial.grids import PoseGrid
from handopt.families.serial.kernels.assemble import assemble_hand_energy
from handopt.families.serial.kernels.collide import open_clear, palm_clear
from handopt.families.serial.kernels.freeset import finger_energy_tables
from handopt.families.serial.packing import pack_shape
from handopt.objects.primitives import FIELDS

__all__ = ["mirror_angle", "shared_hand_fields", "iter_shared_hand_fields", "BISECT_ALL_ABOVE"]

#: With more distinct command nodes than this, locating every boundary point and using
#: them as sources of the transform is cheaper than testing each edge against each
#: command (measured on Model W groups at 8 and 12 samples per joint: 90 nodes favour
#: the tests by 20 %, 250 nodes favour locating every point by 15 %, 640 by 40 %).
BISECT_ALL_ABOVE = 128


def mirror_angle(shape, thetas: np.ndarray, period: float) -> float | None:
    """β on the θ grid with mirror(shape) = R(β)·shape, or None.

    Checked on boundary samples: every mirrored point turned by −β must lie on the
    boundary of the shape (|sdf| < 1e-9 m).
    """
    pts = np.concatenate(shape.boundary())
    mirrored = pts * [-1.0, 1.0]
    cands = [0.0] if period == 0.0 else list(thetas - thetas[0])
    for beta in cands:
        c, s = math.cos(-beta), math.sin(-beta)
        rot = mirrored @ np.array([[c, s], [-s, c]])
        if np.abs(shape.sdf(rot)).max() < 1e-9:
            return float(beta)
    return None


_MIRROR_CACHE: dict = {}


def _mirror_angle_cached(shape, thetas: np.ndarray, period: float) -> float | None:
    """:func:`mirror_angle`, remembered per shape and θ grid: a sweep worker meets the
    same few objects in every task, and the test costs a few hundred distance samples."""
    prims = tuple((f, None if getattr(shape, f) is None else (getattr(shape, f).shape, getattr(shape, f).tobytes()))
                  for f in FIELDS)
    key = (prims, np.asarray(thetas, float).tobytes(), float(period))
    if key not in _MIRROR_CACHE:
        if len(_MIRROR_CACHE) >= 256:
            _MIRROR_CACHE.clear()
        _MIRROR_CACHE[key] = mirror_angle(shape, thetas, period)
    return _MIRROR_CACHE[key]


def _key(poses: np.ndarray) -> np.ndarray:
    # merge poses that differ only by the rounding of x + p/2 and friends
    return np.round(poses / 1e-9).astype(np.int64)


def _unique_rows(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first, inverse) of the distinct rows of ``keys`` (m, 3) int64, in lexicographic
    order, as ``np.unique(keys, axis=0, return_index=True, return_inverse=True)`` gives
    them; by a stable lexsort, several times faster than its sort of row records."""
    order = np.lexsort(keys.T[::-1])
    ks = keys[order]
    new = np.empty(len(keys), dtype=bool)
    new[:1] = True
    new[1:] = np.any(ks[1:] != ks[:-1], axis=1)
    inv = np.empty(len(keys), dtype=np.int64)
    inv[order] = np.cumsum(new) - 1
    return order[new], inv


def shared_hand_fields(fms: list[FingerModel], shape, grid: PoseGrid, commands: list[np.ndarray],
                       constants: Constants, res: Resolution) -> list[HandField]:
    """Hand fields of designs with one finger geometry and different palms (a list; see
    :func:`iter_shared_hand_fields`)."""
    return list(iter_shared_hand_fields(fms, shape, grid, commands, constants, res))


def iter_shared_hand_fields(fms: list[FingerModel], shape, grid: PoseGrid, commands: list[np.ndarray],
                            constants: Constants, res: Resolution, parts: bool = True):
    """Hand fields of designs with one finger geometry and different palms, one at a time.

    Parameters
    ----------
    fms : finger models (same topology, d, φ; any palms), all valid.
    commands : per design, (C_i, 2) flat node indices (left, right).

    parts : bool
        Keep the fingers' parts ``E_left``/``E_right`` (False: they are None, which
        saves two thirds of the memory when only E is scored).

    Yields
    ------
    One :class:`HandField` per design, as :func:`handopt.families.serial.fields.hand_field` gives.
    """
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
    feasible = []
    for i, fm in enumerate(fms):
        ok = palm_clear(*packed, float(shape.L), constants.r_link, fm.design.palm, np.ascontiguousarray(world))
        for r in (False, True):
            pk = packed_m if side_of[(i, r)] == "M" else packed
            ok &= open_clear(types, np.array(d0.d), np.array(d0.phi), np.ascontiguousarray(nodes_v[i][fm.open_idx]),
                             *pk, float(shape.L), constants.r_link, np.ascontiguousarray(fposes[(i, r)]))
        feasible.append(ok)
    # one kernel call per object side: every set's poses, collisions and boundary points shared
    set_of = {i: g for g, idx in enumerate(sets) for i in idx}
    lookup = {}
    for tag, wants in sides.items():
        first, inv = _unique_rows(_key(np.concatenate([fposes[w] for w in wants])))
        allp = np.ascontiguousarray(np.concatenate([fposes[w] for w in wants])[first])
        rowmap = np.full((len(sets), len(allp)), -1, dtype=np.int64)
        for b, (i, _) in enumerate(wants):
            rowmap[set_of[i], inv[b * n:(b + 1) * n][feasible[i]]] = 0
        for g in range(len(sets)):
            hit = rowmap[g] >= 0
            rowmap[g, hit] = np.arange(hit.sum())
        R = (rowmap >= 0).sum(axis=1)
        C = np.array([len(v) for v in nodes])
        out_off = np.concatenate([[0], np.cumsum(R * C)]).astype(np.int64)
        cmd_off = np.concatenate([[0], np.cumsum(C)]).astype(np.int64)
        bisect_all = max(C) > BISECT_ALL_ABOVE
        E, feas = finger_energy_tables(
            types, np.array(d0.d), np.array(d0.phi), gvals, fms[0].grid.weights,
            np.stack([fms[idx[0]].admissible for idx in sets]),
            np.array([fms[idx[0]].open_idx for idx in sets], dtype=np.int64),
            *(packed if tag == "S" else packed_m), float(shape.L), constants.r_link, -1.0, allp, rowmap,
            np.concatenate(nodes).astype(np.int64), cmd_off, out_off, int(res.boundary_iterations), bisect_all)
        feas_off = np.concatenate([[0], np.cumsum(R)])
        for b, (i, r) in enumerate(wants):
            g = set_of[i]
            if R[g] == 0:
                lookup[(i, r)] = (None, None, np.zeros(n, bool), nodes[g])
                continue
            rows = np.where(feasible[i], rowmap[g, inv[b * n:(b + 1) * n]], 0)
            Eg = E[out_off[g]:out_off[g + 1]].reshape(R[g], C[g])
            lookup[(i, r)] = (Eg, rows, feas[feas_off[g]:feas_off[g + 1]][rows] & feasible[i], nodes[g])
    shp = grid.shape
    empty = np.full((1, 1), np.inf)
    for i, fm in enumerate(fms):
        cm = commands[i]
        fe = lookup[(i, False)][2] & lookup[(i, True)][2]
        args = []
        for side, r in ((0, False), (1, True)):
            Eg, rows, _, nd = lookup[(i, r)]
            if Eg is None:  # no feasible pose at all: fe is all False
                args += [empty, np.zeros(n, np.int64), np.zeros(len(cm), np.int64)]
            else:
                args += [Eg, rows.astype(np.int64), np.searchsorted(nd, cm[:, side]).astype(np.int64)]
        el, er, E = assemble_hand_energy(*args, fe, parts)
        yield HandField(grid, E.reshape((-1,) + shp), fe.reshape(shp), cm,
                        el.reshape((-1,) + shp) if parts else None, er.reshape((-1,) + shp) if parts else None)
