"""Wrench fields: w(c; q) = −(∂E/∂x, ∂E/∂y, (1/L)∂E/∂θ) by finite differences (§3–4)."""
from __future__ import annotations

import numpy as np

__all__ = ["wrench_field"]


def _diff(E, feas, axis, h, wrap):
    """Central difference along ``axis`` (one-sided next to infeasible poses).

    E : (C, nx, ny, nt); feas : (nx, ny, nt). Returns (C, nx, ny, nt) with NaN where
    no valid difference exists.
    """
    ax = axis + 1
    n = E.shape[ax]
    if wrap:
        Ep = np.roll(E, -1, axis=ax)
        Em = np.roll(E, 1, axis=ax)
        fp = np.roll(feas, -1, axis=axis)
        fm = np.roll(feas, 1, axis=axis)
    else:
        pad = [(0, 0)] * E.ndim
        pad[ax] = (1, 1)
        Epad = np.pad(E, pad, constant_values=np.inf)
        fpad = np.pad(feas, [(1, 1) if i == axis else (0, 0) for i in range(feas.ndim)], constant_values=False)
        sl = lambda a, s, e, dim: a[(slice(None),) * dim + (slice(s, e),)]
        Ep = sl(Epad, 2, n + 2, ax)
        Em = sl(Epad, 0, n, ax)
        fp = sl(fpad, 2, n + 2, axis)
        fm = sl(fpad, 0, n, axis)
    with np.errstate(invalid="ignore"):
        central = (Ep - Em) / (2 * h)
        fwd = (Ep - E) / h
        bwd = (E - Em) / h
    out = np.where(fp & fm, central, np.where(fp, fwd, np.where(fm, bwd, np.nan)))
    return np.where(feas, out, np.nan)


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
    (C, nx, ny, nt, D) float64, D = 2 or 3, in newtons; rows with any NaN component
    mean "no wrench" for that command there.
    """
    hx, hy, ht = steps
    comps = [-_diff(E, feasible, 0, hx, False), -_diff(E, feasible, 1, hy, False)]
    if not two_d:
        comps.append(-_diff(E, feasible, 2, ht, True) / L)
    W = np.stack(comps, axis=-1)
    bad = np.isnan(W).any(axis=-1)
    W[bad] = np.nan
    return W
