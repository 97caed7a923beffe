"""Several palm-admissible sets of one finger at one pose, in one masked search.

The palm only removes nodes, so the designs of one finger geometry with different palm
widths share every collision test and boundary point of a pose. :func:`_lane_rows` finds
every set's free component in one breadth-first search that carries the components as
bits of an int64 mask (one lane per set, :data:`LANES` at a time), places each boundary
point in every set whose component reaches its edge, and transforms each set's sources.
Per set this is exactly the single-set computation of :mod:`handopt.families.serial.kernels.freeset`, which
calls it, so the tables are the same bit for bit.
"""
from __future__ import annotations

import numpy as np

from handopt.families.serial.kernels.boundary import _sources_at
from handopt.families.serial.kernels.gridgraph import _pass
from handopt.jit import kernel, nrt_free

__all__ = ["LANES"]


@kernel(inline="always")
def _row_span(g, r, cmd_off, out_off):
    """(first command, command count, flat offset) of row r of set g's table in the output."""
    c0 = cmd_off[g]
    C = cmd_off[g + 1] - c0
    return c0, C, out_off[g] + r * C


@kernel(inline="always")
def _touched(j, cmask, adm_j, nb):
    """Does some set's component (bits of ``cmask``, ``adm_j`` those admitting j) reach a
    neighbour of node j? Most penetrating nodes are inside the object's region, and the
    test is much cheaper than the call that would find no edge."""
    if adm_j == 0:
        return False
    for e in range(nb.shape[1]):
        i = nb[j, e]
        if i >= 0 and cmask[i] & adm_j != 0:
            return True
    return False


@kernel(inline="always")
def _same_row(V, g, N):
    """Does row g of V equal row g − 1 (every value, bit for bit)?"""
    for i in range(N):
        if V[g, i] != V[g - 1, i]:
            return False
    return True


LANES = 62  # admissible sets handled together: one bit each in an int64 mask


@nrt_free
def _lane_rows(p, g0, g1, rowmap, opens, admbits, col, far, nb, N, V, cmask, queue, inq,
               types, gvals, segs, stride, x, y, c, s, circ, ell, cap, verts, offs, bound, r_link,
               iters, seg, wact, wlip, wf, wb, w, nodes, n, k, cmd_nodes, cmd_off, out_off, feas_off, E, feasible):
    """Rows of pose p for sets g0 … g1−1 together (the all-boundary-points path).

    One breadth-first search carries every set's component as a bit mask (a node joins
    set g's component from a neighbour in it when it is free and admissible in g), the
    boundary points are placed in every set whose component reaches the edge, then each
    set's sources ``V[g]`` (one row per set, at most LANES) are transformed. Per set this is exactly the
    single-set computation, so the tables are the same.
    """
    nl = g1 - g0
    for i in range(N):
        cmask[i] = 0
        inq[i] = False
    head = 0
    count = 0
    for g in range(g0, g1):
        o = opens[g]
        if rowmap[g, p] < 0 or col[o]:
            continue
        cmask[o] |= np.int64(1) << (g - g0)
        if not inq[o]:
            inq[o] = True
            queue[count] = o  # head is 0 here
            count += 1
    K2 = nb.shape[1]
    while count > 0:
        i = queue[head]
        head += 1  # a ring of N slots (no node is queued twice at once), wrapped without %
        if head == N:
            head = 0
        count -= 1
        inq[i] = False
        mi = cmask[i]
        for e in range(K2):
            j = nb[i, e]
            if j < 0 or col[j]:
                continue
            new = mi & admbits[j] & ~cmask[j]
            if new != 0:
                cmask[j] |= new
                if not inq[j]:
                    inq[j] = True
                    t = head + count
                    queue[t - N if t >= N else t] = j
                    count += 1
    for i in range(N):
        mi = cmask[i]
        for g in range(nl):
            V[g, i] = 0.0 if (mi >> g) & 1 else np.inf
    if not far:  # boundary points as sources at j, as in the single-set path
        for j in range(N):
            if col[j] and _touched(j, cmask, admbits[j], nb):
                _sources_at(j, cmask, admbits[j], V, nl, types, gvals, segs, stride, nb, nodes, w, x, y, c, s,
                            circ, ell, cap, verts, offs, bound, r_link, iters, seg, wact, wlip, wf, wb)
    # The palms' sets differ only near the palm, where many poses' components do not
    # reach: a set whose sources equal the previous set's takes its transform.
    same = np.int64(0)
    for g in range(1, nl):
        if _same_row(V, g, N):
            same |= np.int64(1) << g
    for g in range(nl):
        if (same >> g) & 1:
            for i in range(N):
                V[g, i] = V[g - 1, i]
            continue
        for b in range(k):
            _pass(V[g], b, gvals, w, n, N, stride)
    for g in range(g0, g1):
        r = rowmap[g, p]
        if r < 0:
            continue
        c0, C, base = _row_span(g, r, cmd_off, out_off)
        if not (cmask[opens[g]] >> (g - g0)) & 1:  # θ_open is blocked
            for cc in range(C):
                E[base + cc] = np.inf
            continue
        feasible[feas_off[g] + r] = True
        for cc in range(C):
            E[base + cc] = V[g - g0, cmd_nodes[c0 + cc]]
