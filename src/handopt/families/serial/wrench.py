"""Wrench fields: w(c; q) = −(∂E/∂x, ∂E/∂y, (1/L)∂E/∂θ) by finite differences (§3–4).

:func:`wrench_field` is the documented wrapper over the numba kernel
:func:`handopt.families.serial.kernels.wrench.wrench_grid`.
"""
from __future__ import annotations

import numpy as np

from handopt.families.serial.kernels.wrench import wrench_grid

__all__ = ["wrench_field"]


def wrench_field(E: np.ndarray, feasible: np.ndarray, steps, L: float, two_d: bool) -> np.ndarray:
    """Wrench of every command at every pose.

    Parameters
    ----------
    E : (C, nx, ny, nt) energies (J), +inf where infeasible.
    feasible : (nx, ny, nt) bool.
    steps : (hx, hy, hθ) grid steps (m, m, rad).
    L : characteristic length (m); torque is divided by it.
    two_d : drop the torque axis (objects with continuous symmetry).

    Returns
    -------
    (C, nx, ny, nt, D) float64, D = 2 or 3, in newtons; a NaN row means "no wrench" for
    that command there (no valid difference along some axis).
    """
    hx, hy, ht = (float(s) for s in steps)
    return wrench_grid(np.ascontiguousarray(E), np.ascontiguousarray(feasible), hx, hy, ht,
                  1.0 / float(L), 2 if two_d else 3)
