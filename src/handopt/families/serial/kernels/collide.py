"""Collision tests of a finger against the object: grid nodes, the open pose, the palm.

For one finger (in its own frame, docs/model.md §3) and an object pose: which nodes of the
joint grid penetrate the object (:func:`_collide`, which skips every subtree of the
joint tree once an ancestor link penetrates or the object is out of its reach, and the
nodes no pose can make part of a free component, :func:`_reachable`); whether the object
keeps off the open configuration (:func:`open_clear`) and off the palm
(:func:`palm_clear`). Used by the energy tables of :mod:`handopt.families.serial.kernels.freeset`.
"""
from __future__ import annotations

import math

import numpy as np

from handopt.families.serial.kernels.boundary import P_JOINT, R_JOINT
from handopt.families.serial.kernels.geometry import shape_segment_distance
from handopt.families.serial.kernels.gridgraph import _component
from handopt.families.serial.kernels.segments import pt_seg_dist
from handopt.jit import kernel, nrt_free

__all__ = ["open_clear", "palm_clear"]


@nrt_free
def _fk(types, d, phi, th, out):
    px = 0.0
    py = 0.0
    al = 0.5 * math.pi
    for j in range(types.shape[0]):
        if types[j] == R_JOINT:
            al += phi[j] + th[j]
            ln = d[j]
        else:
            al += phi[j]
            ln = d[j] + th[j]
        qx = px + ln * math.cos(al)
        qy = py + ln * math.sin(al)
        out[j, 0] = px
        out[j, 1] = py
        out[j, 2] = qx
        out[j, 3] = qy
        px = qx
        py = qy


@nrt_free
def _seg_penetrates(ax, ay, bx, by, x, y, c, s, circ, ell, cap, verts, offs, bound, r):
    """Does the capsule (AB, radius r) in the finger frame penetrate the object at (x, y, θ)?"""
    if pt_seg_dist(x, y, ax, ay, bx, by) >= bound:
        return False
    ox0 = c * (ax - x) + s * (ay - y)
    oy0 = -s * (ax - x) + c * (ay - y)
    ox1 = c * (bx - x) + s * (by - y)
    oy1 = -s * (bx - x) + c * (by - y)
    return shape_segment_distance(circ, ell, cap, verts, offs, ox0, oy0, ox1, oy1, r, True) < r


@kernel
def _prepare(types, d, phi, gvals):
    k = types.shape[0]
    n = gvals.shape[1]
    N = 1
    for _ in range(k):
        N *= n
    stride = np.empty(k, dtype=np.int64)
    sz = 1
    for a in range(k - 1, -1, -1):
        stride[a] = sz
        sz *= n
    nodes = np.empty((N, k))
    for i in range(N):
        for a in range(k):
            nodes[i, a] = gvals[a, (i // stride[a]) % n]
    segs = np.empty((N, k, 4))
    for i in range(N):
        _fk(types, d, phi, nodes[i], segs[i])
    reach = np.zeros(k)  # reach of the links after j, from joint point P_j
    for j in range(k - 2, -1, -1):
        ln = d[j + 1] + (gvals[j + 1, n - 1] if types[j + 1] == P_JOINT else 0.0)
        reach[j] = reach[j + 1] + ln
    total_reach = reach[0] + d[0] + (gvals[0, n - 1] if types[0] == P_JOINT else 0.0)
    return N, stride, nodes, segs, reach, total_reach


@nrt_free
def _collide(types, d, phi, gvals, circ, ell, cap, verts, offs, L, r_link, x, y, c, s, N, stride,
             segs, reach, total_reach, live, status, col):
    """Which grid nodes penetrate the object at one pose (palm-independent); ``col`` (N,).

    Returns True when the object is out of every link's reach (then ``col`` is all False).
    A link's subtree is skipped once an ancestor link penetrates or the object is beyond
    the subtree's reach. Subtrees without a ``live`` prefix (:func:`_live_prefixes` of
    :func:`_reachable`) are not tested and read as not penetrating: such a node is in no
    component and ends no boundary edge at any pose, so its flag is never read.
    """
    k = types.shape[0]
    n = gvals.shape[1]
    bound = L + r_link
    far = math.hypot(x, y) >= total_reach + bound
    if far:
        for i in range(N):
            col[i] = False
        return True
    for lev in range(k):
        width = n ** (lev + 1)
        sub = stride[lev]
        par = -1  # pre // n, counted rather than divided (an integer division per node is dear)
        ch = n - 1
        for pre in range(width):
            ch += 1
            if ch == n:
                ch = 0
                par += 1
            if lev > 0:
                ps = status[lev - 1, par]
                if ps == 2 or ps == 3:
                    status[lev, pre] = ps
                    continue
            if not live[lev, pre]:
                status[lev, pre] = 3
                continue
            node = pre * sub
            ax = segs[node, lev, 0]
            ay = segs[node, lev, 1]
            bx = segs[node, lev, 2]
            by = segs[node, lev, 3]
            if _seg_penetrates(ax, ay, bx, by, x, y, c, s, circ, ell, cap, verts, offs, bound, r_link):
                status[lev, pre] = 2
            elif lev < k - 1 and (bx - x) * (bx - x) + (by - y) * (by - y) >= (bound + reach[lev]) ** 2:
                # out of the subtree's reach (a skip only: a child tested instead would be found clear)
                status[lev, pre] = 3
            else:
                status[lev, pre] = 1
    for i in range(N):
        col[i] = status[k - 1, i] == 2
    return False


@kernel
def _live_prefixes(live_nodes, k, n, N, stride):
    """(k, N) bool: entry (lev, pre) tells whether a node whose first lev+1 joint indices
    are those of prefix ``pre`` is in ``live_nodes`` (N,) bool."""
    live = np.zeros((k, N), dtype=np.bool_)
    for i in range(N):
        if live_nodes[i]:
            for lev in range(k):
                live[lev, i // stride[lev]] = True
    return live


@kernel
def _reachable(adms, opens, nb, N):
    """(N,) bool: nodes in some set's component of θ_open with no object. Only these can
    join a component or end a boundary edge at any pose (the object only removes nodes)."""
    out = np.zeros(N, dtype=np.bool_)
    comp = np.zeros(N, dtype=np.bool_)
    queue = np.empty(N, dtype=np.int64)
    for g in range(adms.shape[0]):
        _component(adms[g], opens[g], nb, N, comp, queue)
        for i in range(N):
            if comp[i]:
                out[i] = True
    return out


@kernel
def open_clear(types, d, phi, th_open, circ, ell, cap, verts, offs, L, r_link, poses):
    """Whether the object at each finger-frame pose (P, 3) keeps off the finger in its
    open configuration ``th_open`` (k,) — the finger's own feasibility test."""
    k = types.shape[0]
    seg = np.empty((k, 4))
    _fk(types, d, phi, th_open, seg)
    P = poses.shape[0]
    out = np.empty(P, dtype=np.bool_)
    for p in range(P):
        c = math.cos(poses[p, 2])
        s = math.sin(poses[p, 2])
        ok = True
        for lk in range(k):
            if _seg_penetrates(seg[lk, 0], seg[lk, 1], seg[lk, 2], seg[lk, 3], poses[p, 0], poses[p, 1], c, s,
                               circ, ell, cap, verts, offs, L + r_link, r_link):
                ok = False
                break
        out[p] = ok
    return out


@kernel
def palm_clear(circ, ell, cap, verts, offs, L, r_link, palm, poses):
    """Whether the object at each world pose (P, 3) keeps off the palm capsule
    (−palm/2, 0)–(palm/2, 0) of radius r_link."""
    P = poses.shape[0]
    out = np.empty(P, dtype=np.bool_)
    for p in range(P):
        c = math.cos(poses[p, 2])
        s = math.sin(poses[p, 2])
        out[p] = not _seg_penetrates(-0.5 * palm, 0.0, 0.5 * palm, 0.0, poses[p, 0], poses[p, 1], c, s,
                                     circ, ell, cap, verts, offs, L + r_link, r_link)
    return out
