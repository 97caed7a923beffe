"""Finger energy tables shared across palm widths and the mirror finger (DESIGN.md §10).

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

from ..hands.serial import Constants
from .freeset import finger_energy_table, palm_clear
from .geometry import pack_shape
from .grids import PoseGrid, Resolution
from .hand import FingerModel, HandField

__all__ = ["mirror_angle", "shared_hand_fields", "BISECT_ALL_ABOVE"]

#: With more distinct command nodes than this, locating every boundary point and using
#: boundary-aware transform passes is cheaper than testing each edge against each command.
BISECT_ALL_ABOVE = 400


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


def _key(poses: np.ndarray) -> np.ndarray:
    # merge poses that differ only by the rounding of x + p/2 and friends
    return np.round(poses / 1e-9).astype(np.int64)


def shared_hand_fields(fms: list[FingerModel], shape, grid: PoseGrid, commands: list[np.ndarray],
                       constants: Constants, res: Resolution) -> list[HandField]:
    """Hand fields of designs with one finger geometry and different palms.

    Parameters
    ----------
    fms : finger models (same topology, d, φ; any palms), all valid.
    commands : per design, (C_i, 2) flat node indices (left, right).

    Returns
    -------
    One :class:`HandField` per design, as :func:`handopt.model.hand.hand_field` gives.
    """
    world = grid.poses()
    beta = mirror_angle(shape, grid.thetas, grid.period)
    packed = pack_shape(shape)
    packed_m = pack_shape(shape, mirror=True)
    d0 = fms[0].design
    types = np.array([1 if c == "P" else 0 for c in d0.topology], dtype=np.int64)
    gvals = np.ascontiguousarray(np.stack(fms[0].grid.values))
    # group palms by admissible set and open configuration
    groups: dict = {}
    for i, fm in enumerate(fms):
        groups.setdefault((fm.admissible.tobytes(), fm.open_idx), []).append(i)
    out: list = [None] * len(fms)
    period = grid.period if grid.period else 2 * math.pi
    for idx in groups.values():
        fm = fms[idx[0]]
        nodes = np.unique(np.concatenate([commands[i].ravel() for i in idx]))
        # finger-frame poses every design of the group needs, left and right
        want = []
        for i in idx:
            p = fms[i].design.palm
            left = world.copy()
            left[:, 0] += p / 2
            right = world.copy()
            right[:, 0] = -world[:, 0] + p / 2
            right[:, 2] = -world[:, 2]
            want.append((left, right))
        tables = {}
        sides = [("S", 0)] if beta is not None else [("S", 0), ("M", 1)]
        for tag, side in sides:
            if beta is not None:
                allp = np.concatenate([w[0] for w in want] + [w[1] for w in want])
                allp = allp.copy()
                # right-finger poses: mirrored object at −θ is the object at −θ + β
                n = len(world)
                for k in range(len(idx)):
                    sl = slice((len(idx) + k) * n, (len(idx) + k + 1) * n)
                    allp[sl, 2] = np.mod(allp[sl, 2] + beta, period) if grid.period else allp[sl, 2] * 0
            else:
                allp = np.concatenate([w[side] for w in want])
            keys = _key(allp)
            uniq, first, inv = np.unique(keys, axis=0, return_index=True, return_inverse=True)
            pk = packed if tag == "S" else packed_m
            E, feas = finger_energy_table(types, np.array(d0.d), np.array(d0.phi), gvals, fm.grid.weights,
                                          fm.admissible, fm.open_idx, *pk, float(shape.L), constants.r_link,
                                          -1.0, np.ascontiguousarray(allp[first]), nodes,
                                          int(res.boundary_iterations), len(nodes) > BISECT_ALL_ABOVE)
            tables[tag] = (E, feas, inv.ravel())
        n = len(world)
        for k, i in enumerate(idx):
            if beta is not None:
                E, feas, inv = tables["S"]
                li = inv[k * n:(k + 1) * n]
                ri = inv[(len(idx) + k) * n:(len(idx) + k + 1) * n]
                EL, fL, ER, fR = E[li], feas[li], E[ri], feas[ri]
            else:
                E, feas, inv = tables["S"]
                li = inv[k * n:(k + 1) * n]
                Em, feasm, invm = tables["M"]
                ri = invm[k * n:(k + 1) * n]
                EL, fL, ER, fR = E[li], feas[li], Em[ri], feasm[ri]
            p = fms[i].design.palm
            clear = palm_clear(*packed, float(shape.L), constants.r_link, p, np.ascontiguousarray(world))
            fe = (fL & fR & clear).reshape(grid.shape)
            cm = commands[i]
            col = np.searchsorted(nodes, cm)
            shp = grid.shape
            el = np.where(fe, EL[:, col[:, 0]].T.reshape((-1,) + shp), np.inf)
            er = np.where(fe, ER[:, col[:, 1]].T.reshape((-1,) + shp), np.inf)
            out[i] = HandField(grid, el + er, fe, cm, el, er)
    return out
