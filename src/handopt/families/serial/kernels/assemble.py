"""Numba kernel that gathers hand energies from shared finger tables (docs/model.md §10).

Used by :func:`handopt.families.serial.tables.iter_shared_hand_fields`: the left and right
fingers' rows of the shared (poses, nodes) tables are added pose by pose, without
stacking the two kernels' blocks into one table first.
"""
from __future__ import annotations

import numpy as np

from handopt.jit import kernel

__all__: list[str] = []  # kernels only; the caller is public


@kernel
def assemble_hand_energy(EtL, EsL, rowsL, colsL, EtR, EsR, rowsR, colsR, fe, parts):
    """(C, P) left, right and hand energies gathered from the sets' tables, +inf where
    the pose is infeasible. A finger's row r at pose p is row r of its table kernel's
    block ``Et`` when r < len(Et), else row r − len(Et) of its wrench-set kernel's block
    ``Es`` (both (rows, nodes), row-major); without ``parts`` the left and right arrays
    are (1, 1) dummies."""
    C = colsL.shape[0]
    P = fe.shape[0]
    nL = EtL.shape[0]
    nR = EtR.shape[0]
    el = np.empty((C, P) if parts else (1, 1))
    er = np.empty((C, P) if parts else (1, 1))
    E = np.empty((C, P))
    for p in range(P):
        if not fe[p]:
            for c in range(C):
                E[c, p] = np.inf
                if parts:
                    el[c, p] = np.inf
                    er[c, p] = np.inf
            continue
        rl = rowsL[p]
        rr = rowsR[p]
        tl = EtL[rl] if rl < nL else EsL[rl - nL]
        tr = EtR[rr] if rr < nR else EsR[rr - nR]
        for c in range(C):
            a = tl[colsL[c]]
            b = tr[colsR[c]]
            E[c, p] = a + b
            if parts:
                el[c, p] = a
                er[c, p] = b
    return el, er, E
