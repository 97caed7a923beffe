"""Energy table of one finger for one palm-admissible set (docs/model.md §3–4).

:func:`finger_energy_table` is the documented single-set wrapper over the numba kernel
:func:`handopt.families.serial.kernels.freeset.finger_energy_tables`, which computes
several palm-admissible sets of one finger geometry at once.
"""
from __future__ import annotations

import numpy as np

from handopt.families.serial.kernels.freeset import finger_energy_tables

__all__ = ["finger_energy_table"]


def finger_energy_table(types, d, phi, gvals, w, adm, open_idx, circ, ell, cap, verts, offs,
                        L, r_link, palm, poses, cmd_nodes, iters, bisect_all=False):
    """Energy table of one finger for a list of object poses.

    Parameters
    ----------
    types : (k,) int64
        0 = R, 1 = P, base to tip.
    d, phi : (k,) float64
        Link lengths (m) and offsets (rad).
    gvals : (k, n) float64
        Grid values per joint; w : (k,) energy weights (J per rad or per m).
    adm : (n**k,) bool
        Palm admissibility per node; ``open_idx`` the flat index of θ_open.
    circ, ell, cap, verts, offs
        The packed object (see :func:`handopt.families.serial.packing.pack_shape`); ``L`` its
        characteristic length (bounding radius about its centroid).
    r_link, palm : float
        Link radius and palm width (m); the palm is the segment (0,0)–(palm,0); a
        negative palm skips the object-on-palm test (the caller makes it).
    poses : (P, 3) float64
        Object poses in the finger frame (x, y, θ).
    cmd_nodes : (C,) int64
        Flat node indices of the commands wanted.
    iters : int
        Bisection steps per boundary edge.
    bisect_all : bool
        Locate every boundary point and take the minimum in one transform with the
        points as sources (cost independent of the number of commands; for large sets),
        instead of bisecting only the edges that can matter to the sampled commands.
        Both give the minimum over F ∪ B.

    Returns
    -------
    E : (P, C) float64
        Settled finger energy (J); +inf where the pose is infeasible for this finger.
    feasible : (P,) bool
        False where the object overlaps the palm or the open configuration.
    """
    P = len(poses)
    C = len(cmd_nodes)
    E, feas = finger_energy_tables(
        types, d, phi, gvals, w, np.asarray(adm, dtype=np.bool_)[None], np.array([open_idx], dtype=np.int64),
        circ, ell, cap, verts, offs, L, r_link, palm, np.ascontiguousarray(poses, dtype=np.float64),
        np.arange(P, dtype=np.int64)[None], np.ascontiguousarray(cmd_nodes, dtype=np.int64),
        np.array([0, C], dtype=np.int64), np.array([0, P * C], dtype=np.int64), int(iters), bool(bisect_all))
    return E.reshape(P, C), feas
