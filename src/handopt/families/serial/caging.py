"""Energy-bounded caging: escape barriers and cage depths (docs/model.md §5).

Documented wrappers over the numba kernels of :mod:`handopt.families.serial.kernels.caging`:
:func:`escape_barrier` (B_c(q), the lowest "max energy along a path" over 6-connected
grid paths from q to the border of the x/y box, by the border flood), :func:`cage_depth`
(B − E), and :func:`_barrier_unionfind`, the union–find formulation the flood is tested
against bit for bit.
"""
from __future__ import annotations

import numpy as np

from handopt.families.serial.kernels.caging import barrier_all, flood_all

__all__ = ["escape_barrier", "cage_depth"]


def _barrier_unionfind(E: np.ndarray, feasible: np.ndarray) -> np.ndarray:
    """The argsort + union–find barrier (same contract as :func:`escape_barrier`);
    kept as the independent formulation the flood is tested against."""
    C, nx, ny, nt = E.shape
    flat = np.ascontiguousarray(E.reshape(C, -1))
    return barrier_all(flat, np.ascontiguousarray(feasible.ravel()), nx, ny, nt).reshape(E.shape)


def escape_barrier(E: np.ndarray, feasible: np.ndarray) -> np.ndarray:
    """Escape barrier B_c(q) for every command.

    Parameters
    ----------
    E : (C, nx, ny, nt) energies (J), +inf where infeasible.
    feasible : (nx, ny, nt) bool.

    Returns
    -------
    (C, nx, ny, nt) barrier (J); +inf where no path reaches the border, and at
    infeasible poses.
    """
    C, nx, ny, nt = E.shape
    flat = np.ascontiguousarray(E.reshape(C, -1), dtype=np.float64)
    B = flood_all(flat, np.ascontiguousarray(feasible.ravel(), dtype=np.bool_), nx, ny, nt)
    return B.reshape(E.shape)


def cage_depth(E: np.ndarray, B: np.ndarray, feasible: np.ndarray) -> np.ndarray:
    """B − E at feasible poses (J), NaN at infeasible ones; +inf when fully enclosed."""
    with np.errstate(invalid="ignore"):
        depth = B - E
    return np.where(feasible, depth, np.nan)
