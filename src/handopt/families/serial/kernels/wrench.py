"""Numba kernels of the wrench fields w(c; q) = −(∂E/∂x, ∂E/∂y, (1/L)∂E/∂θ) (§3–4).

The public wrapper is :func:`handopt.families.serial.wrench.wrench_field`.
"""
from __future__ import annotations

import numpy as np

from handopt.jit import kernel, nrt_free

__all__: list[str] = []  # kernels only; the wrapper is public


@nrt_free
def _diff(E, feas, c, i, j, t, axis, h, nx, ny, nt):
    """Central difference of E[c] at (i, j, t) along axis (one-sided next to infeasible
    poses); NaN when neither neighbour is feasible. θ (axis 2) wraps around."""
    if axis == 0:
        okm = i > 0 and feas[i - 1, j, t]
        okp = i < nx - 1 and feas[i + 1, j, t]
        em = E[c, i - 1, j, t] if okm else 0.0
        ep = E[c, i + 1, j, t] if okp else 0.0
    elif axis == 1:
        okm = j > 0 and feas[i, j - 1, t]
        okp = j < ny - 1 and feas[i, j + 1, t]
        em = E[c, i, j - 1, t] if okm else 0.0
        ep = E[c, i, j + 1, t] if okp else 0.0
    else:
        tm = (t - 1) % nt
        tp = (t + 1) % nt
        okm = feas[i, j, tm]
        okp = feas[i, j, tp]
        em = E[c, i, j, tm]
        ep = E[c, i, j, tp]
    e0 = E[c, i, j, t]
    if okm and okp:
        return (ep - em) / (2.0 * h)
    if okp:
        return (ep - e0) / h
    if okm:
        return (e0 - em) / h
    return np.nan


@kernel
def wrench_grid(E, feas, hx, hy, ht, inv_L, D):
    C, nx, ny, nt = E.shape
    W = np.full((C, nx, ny, nt, D), np.nan)
    hs = (hx, hy, ht)
    for i in range(nx):
        for j in range(ny):
            for t in range(nt):
                if not feas[i, j, t]:
                    continue
                for c in range(C):
                    ok = True
                    for a in range(D):
                        g = _diff(E, feas, c, i, j, t, a, hs[a], nx, ny, nt)
                        if np.isnan(g):
                            ok = False
                            break
                        W[c, i, j, t, a] = -g * (inv_L if a == 2 else 1.0)
                    if not ok:
                        for a in range(D):
                            W[c, i, j, t, a] = np.nan
    return W
