"""The sources a finger settles on, labelled (serial revision 2, docs/model.md §4).

:func:`_best_edge_into` picks, for a penetrating node j, the lowest boundary point on an
edge into it from the free component (only that one can be a minimiser: all of them
propagate from j alike), and :func:`_pass_labels` is the weighted-L1 transform that
carries, for every node, the label of the source it settles on. Used by
:mod:`handopt.families.serial.kernels.gradients`.
"""
from __future__ import annotations

import numpy as np

from handopt.families.serial.kernels.boundary import _bisect, _edge_into, _edge_step, _isolate, _refine
from handopt.jit import nrt_free


@nrt_free
def _pass_labels(v, lab, b, gvals, w, n, N, stride):
    """1-D weighted-L1 transform along axis b with labels: v ← min_s v(s) + w_b·|s − ·|,
    and ``lab`` the label of the minimising source (lower label on equal values). The same
    additions in the same order as :func:`handopt.families.serial.kernels.gridgraph._pass`."""
    st = stride[b]
    step = w[b] * (gvals[b, 1] - gvals[b, 0])
    block = n * st
    for outer in range(0, N, block):
        for r in range(outer, outer + st):
            for m in range(1, n):
                node = r + m * st
                prev = node - st
                cand = v[prev] + step
                if cand < v[node] or (cand == v[node] and lab[prev] < lab[node]):
                    v[node] = cand
                    lab[node] = lab[prev]
            for m in range(n - 2, -1, -1):
                node = r + m * st
                prev = node + st
                cand = v[prev] + step
                if cand < v[node] or (cand == v[node] and lab[prev] < lab[node]):
                    v[node] = cand
                    lab[node] = lab[prev]


@nrt_free
def _best_edge_into(j, comp, types, gvals, segs, stride, nb, nodes, w, x, y, c, s, circ, ell, cap, verts, offs,
                    bound, r_link, iters, seg, wact, wlip, wf, fstamp, bc, bstamp, stamp):
    """The lowest boundary point on an edge into the penetrating node j from the free
    component: returns (edge slot, its value b); slot −1 when no component node
    neighbours j. As in :func:`handopt.families.serial.kernels.boundary._sources_at`,
    with several edges each is first isolated and only those whose bracket can still be
    the lowest are refined; equal values keep the lower slot. A refined edge's b is kept
    in ``bc[j, e]`` (valid while ``bstamp[j, e] == stamp``), an isolated one's bracket in
    ``wf[j, e]`` with its links' state in ``wact[j, e]``, ``wlip[j, e]`` (valid while
    ``fstamp[j, e] == stamp``): the palm-admissible sets of one pose share both, since
    isolation depends on the edge and the pose only."""
    n = gvals.shape[1]
    K2 = nb.shape[1]
    ne = 0
    last = -1
    for e in range(K2):
        i = nb[j, e]
        if i >= 0 and comp[i]:
            ne += 1
            last = e
    if ne == 0:
        return -1, 0.0
    if ne == 1:
        if bstamp[j, last] != stamp:
            i, a, dirn = _edge_into(nb, j, last)
            bc[j, last] = _bisect(types, gvals, segs, stride, i, a, dirn, x, y, c, s, circ, ell, cap, verts, offs,
                                  bound, r_link, iters, seg, wact[j, last], wlip[j, last])
            bstamp[j, last] = stamp
        return last, bc[j, last]
    up = np.inf  # the least upper bound of the edges' values (their free ends, or exact)
    for e in range(K2):
        i = nb[j, e]
        if i < 0 or not comp[i]:
            continue
        i, a, dirn = _edge_into(nb, j, e)
        if bstamp[j, e] == stamp:
            u = w[a] * abs(nodes[j, a] - bc[j, e])
        else:
            if fstamp[j, e] != stamp:
                lo, hi, glo, ghi, ux, uy = _isolate(types, gvals, segs, stride, i, a, dirn, x, y, c, s, circ, ell,
                                                    cap, verts, offs, bound, r_link, iters, seg, wact[j, e],
                                                    wlip[j, e])
                wf[j, e, 0] = lo
                wf[j, e, 1] = hi
                wf[j, e, 2] = glo
                wf[j, e, 3] = ghi
                wf[j, e, 4] = ux
                wf[j, e, 5] = uy
                fstamp[j, e] = stamp
            base, step = _edge_step(gvals, stride, n, i, a, dirn)
            u = w[a] * abs(nodes[j, a] - (base + wf[j, e, 0] * step))
        if u < up:
            up = u
    best = np.inf
    eb = -1
    bb = 0.0
    for e in range(K2):
        i = nb[j, e]
        if i < 0 or not comp[i]:
            continue
        i, a, dirn = _edge_into(nb, j, e)
        if bstamp[j, e] != stamp:
            base, step = _edge_step(gvals, stride, n, i, a, dirn)
            if w[a] * abs(nodes[j, a] - (base + wf[j, e, 1] * step)) > up + 1e-15:
                continue  # even its bracket's far end is above another edge's value
            # (refining changes wact[j, e]; the bracket is not needed again once b is kept)
            bc[j, e] = _refine(types, gvals, segs, stride, i, a, dirn, x, y, c, s, circ, ell, cap, verts, offs,
                               bound, r_link, iters, seg, wact[j, e], wlip[j, e], wf[j, e, 0], wf[j, e, 1],
                               wf[j, e, 2], wf[j, e, 3], wf[j, e, 4], wf[j, e, 5])
            bstamp[j, e] = stamp
        val = w[a] * abs(nodes[j, a] - bc[j, e])
        if val < best:
            best = val
            eb = e
            bb = bc[j, e]
    return eb, bb
