"""The joint grid as a graph: neighbours, free components and weighted-L1 transforms.

Nodes are flat indices of the ``n**k`` grid (axis a has stride ``stride[a]``). The
transform computes, for source values v, min over sources s of v(s) + U(s; ·) with
U(θ; c) = Σ_j w_j |θ_j − c_j| — the settled energy of every command node at once
(docs/model.md §3). Used by :mod:`handopt.families.serial.kernels.freeset`.
"""
from __future__ import annotations

import numpy as np

from handopt.jit import kernel, nrt_free


@nrt_free
def _pass(v, b, gvals, w, n, N, stride):
    """1-D weighted-L1 transform along axis b, in place: v ← min_s v(s) + w_b·|s − ·|.

    Two sweeps per grid line (the grid steps are uniform). The lines are independent, so
    each sweep step runs across many lines at once: contiguous rows of st lines (st > 1)
    vectorise, and for the last axis (st = 1) the interleaved lines at least hide the
    latency of each line's chain. Every node gets the same operations in the same order
    as one line at a time, so the result is the same bit for bit.
    """
    st = stride[b]
    step = w[b] * (gvals[b, 1] - gvals[b, 0])
    if st == 1:
        for m in range(1, n):
            for node in range(m, N, n):
                cand = v[node - 1] + step
                v[node] = cand if cand < v[node] else v[node]
        for m in range(n - 2, -1, -1):
            for node in range(m, N, n):
                cand = v[node + 1] + step
                v[node] = cand if cand < v[node] else v[node]
        return
    block = n * st
    for outer in range(0, N, block):
        for m in range(1, n):
            row = outer + m * st
            for node in range(row, row + st):
                cand = v[node - st] + step
                v[node] = cand if cand < v[node] else v[node]
        for m in range(n - 2, -1, -1):
            row = outer + m * st
            for node in range(row, row + st):
                cand = v[node + st] + step
                v[node] = cand if cand < v[node] else v[node]


@nrt_free
def _transform(v, gvals, w, n, k, N, stride, cmd_nodes, out_row):
    """min over the sources in ``v`` (initial values, +inf elsewhere) of value + U(·; c),
    for each command node; ``v`` is overwritten."""
    for b in range(k):
        _pass(v, b, gvals, w, n, N, stride)
    for c in range(cmd_nodes.shape[0]):
        out_row[c] = v[cmd_nodes[c]]


@nrt_free
def _sources(comp, N, v):
    for i in range(N):
        v[i] = 0.0 if comp[i] else np.inf


@kernel
def _neighbours(n, k, N, stride):
    """(N, 2k) neighbour table: node ± one step along each axis, −1 off the grid."""
    nb = np.full((N, 2 * k), -1, dtype=np.int64)
    for i in range(N):
        for a in range(k):
            ia = (i // stride[a]) % n
            if ia > 0:
                nb[i, 2 * a] = i - stride[a]
            if ia < n - 1:
                nb[i, 2 * a + 1] = i + stride[a]
    return nb


@nrt_free
def _component(free, open_idx, nb, N, comp, queue):
    for i in range(N):
        comp[i] = False
    comp[open_idx] = True
    queue[0] = open_idx
    head = 0
    tail = 1
    K2 = nb.shape[1]
    while head < tail:
        i = queue[head]
        head += 1
        for e in range(K2):
            j = nb[i, e]
            if j >= 0 and free[j] and not comp[j]:
                comp[j] = True
                queue[tail] = j
                tail += 1


@nrt_free
def _component_edges(adm, open_idx, col, nb, N, free, comp, queue, edges, want_edges):
    """Free component of θ_open for one admissible set, and its boundary edges.

    Returns ``(ok, m)``: ok False when θ_open itself is blocked; ``m`` boundary edges
    (node i of the component, axis a, direction ±1 toward an admissible penetrating
    neighbour) written to ``edges``.
    """
    for i in range(N):
        free[i] = adm[i] and not col[i]
    if not free[open_idx]:
        return False, 0
    _component(free, open_idx, nb, N, comp, queue)
    m = 0
    if not want_edges:
        return True, 0
    K2 = nb.shape[1]
    for i in range(N):
        if not comp[i]:
            continue
        for e in range(K2):
            j = nb[i, e]
            if j >= 0 and adm[j] and col[j]:
                edges[m, 0] = i
                edges[m, 1] = e // 2
                edges[m, 2] = 1 if e % 2 else -1
                m += 1
    return True, m
