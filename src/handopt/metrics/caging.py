"""Energy-bounded caging: escape barriers and cage depths (DESIGN.md §5).

The barrier B_c(q) is the lowest "max energy along a path" over 6-connected grid paths
from q to the border of the x/y box (θ wraps, infeasible poses block). It is computed for
all poses at once by adding poses in increasing energy with a union–find: when a
component first touches the border at level e, every pose in it gets B = e.
"""
from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["escape_barrier", "cage_depth"]


@njit(cache=True)
def _find(parent, i):
    root = i
    while parent[root] != root:
        root = parent[root]
    while parent[i] != root:
        nxt = parent[i]
        parent[i] = root
        i = nxt
    return root


@njit(cache=True)
def _barrier_one(E, feas, nx, ny, nt, B, parent, escaped, head, tail, nxt, added):
    P = nx * ny * nt
    for i in range(P):
        B[i] = np.inf
        parent[i] = i
        escaped[i] = False
        head[i] = i
        tail[i] = i
        nxt[i] = -1
        added[i] = False
    order = np.argsort(E)
    for oi in range(P):
        i = order[oi]
        if not feas[i]:
            continue
        e = E[i]
        if not np.isfinite(e):
            continue
        added[i] = True
        it = i // (ny * nt)
        jt = (i // nt) % ny
        kt = i % nt
        if it == 0 or it == nx - 1 or jt == 0 or jt == ny - 1:
            escaped[i] = True
            B[i] = e
        for dn in range(6):
            a = it
            b = jt
            c = kt
            if dn == 0:
                a -= 1
            elif dn == 1:
                a += 1
            elif dn == 2:
                b -= 1
            elif dn == 3:
                b += 1
            elif dn == 4:
                if nt < 2:
                    continue
                c = (c - 1) % nt
            else:
                if nt < 3:
                    continue
                c = (c + 1) % nt
            if a < 0 or a >= nx or b < 0 or b >= ny:
                continue
            j = (a * ny + b) * nt + c
            if not added[j]:
                continue
            ri = _find(parent, i)
            rj = _find(parent, j)
            if ri == rj:
                continue
            ei = escaped[ri]
            ej = escaped[rj]
            if ei != ej:
                # the not-yet-escaped side escapes now, at level e
                r = rj if ei else ri
                m = head[r]
                while m != -1:
                    B[m] = e
                    m = nxt[m]
            # merge lists: rj into ri
            nxt[tail[ri]] = head[rj]
            tail[ri] = tail[rj]
            parent[rj] = ri
            escaped[ri] = ei or ej
        # a pose whose own component has escaped earlier keeps its assignment
        r = _find(parent, i)
        if escaped[r] and B[i] == np.inf:
            B[i] = e


@njit(cache=True)
def _barrier_all(E, feas, nx, ny, nt):
    C = E.shape[0]
    P = E.shape[1]
    out = np.empty((C, P))
    parent = np.empty(P, dtype=np.int64)
    escaped = np.empty(P, dtype=np.bool_)
    head = np.empty(P, dtype=np.int64)
    tail = np.empty(P, dtype=np.int64)
    nxt = np.empty(P, dtype=np.int64)
    added = np.empty(P, dtype=np.bool_)
    B = np.empty(P)
    for c in range(C):
        _barrier_one(E[c], feas, nx, ny, nt, B, parent, escaped, head, tail, nxt, added)
        out[c] = B
    return out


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
    flat = np.ascontiguousarray(E.reshape(C, -1))
    B = _barrier_all(flat, np.ascontiguousarray(feasible.ravel()), nx, ny, nt)
    return B.reshape(E.shape)


def cage_depth(E: np.ndarray, B: np.ndarray, feasible: np.ndarray) -> np.ndarray:
    """B − E at feasible poses (J), NaN at infeasible ones; +inf when fully enclosed."""
    with np.errstate(invalid="ignore"):
        depth = B - E
    return np.where(feasible, depth, np.nan)
