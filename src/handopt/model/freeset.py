"""The finger energy kernel: free sets, sub-cell boundaries and energy tables.

For one finger (in its own frame, DESIGN.md §3–4) and a list of object poses, computes
for every pose and every requested command node

    E_f(c; q) = min { U(θ; c) : θ ∈ F(q) ∪ B(q) },   U(θ; c) = Σ_j w_j |θ_j − c_j|,

where F(q) is the grid component containing θ_open of configurations that are palm-
admissible and do not penetrate the object, and B(q) are the boundary points: along every
grid edge from a node of F(q) to a palm-admissible neighbour that penetrates the object,
the last free point found by ``iters`` bisection steps on the penetration predicate. The
minimum over F ∪ B is a weighted-L1 distance transform, done separably: for each axis a,
a 1-D pass along a that also sees the boundary points lying on a-lines, then plain passes
along the other axes; the result is the minimum over the axes.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .geometry import pt_seg_dist, shape_segment_distance

__all__ = ["finger_energy_table", "finger_sources"]

R_JOINT = 0
P_JOINT = 1


@njit(cache=True)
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


@njit(cache=True)
def _seg_penetrates(ax, ay, bx, by, x, y, c, s, circ, ell, cap, verts, offs, bound, r):
    """Does the capsule (AB, radius r) in the finger frame penetrate the object at (x, y, θ)?"""
    if pt_seg_dist(x, y, ax, ay, bx, by) >= bound:
        return False
    ox0 = c * (ax - x) + s * (ay - y)
    oy0 = -s * (ax - x) + c * (ay - y)
    ox1 = c * (bx - x) + s * (by - y)
    oy1 = -s * (bx - x) + c * (by - y)
    return shape_segment_distance(circ, ell, cap, verts, offs, ox0, oy0, ox1, oy1, r) < r


@njit(cache=True)
def _line_start(i, stride_a, n):
    return (i // stride_a) % n == 0


@njit(cache=True)
def _pass_boundary(v, comp, bup, bdn, a, gvals, w, n, N, stride, use_b):
    """1-D L1 transform along axis a from grid sources and (optionally) a's boundary points."""
    st = stride[a]
    for i in range(N):
        if not _line_start(i, st, n):
            continue
        last = -np.inf
        for m in range(n):
            node = i + m * st
            g = gvals[a, m]
            if comp[node]:
                last = g
            v[node] = w[a] * (g - last) if last > -np.inf else np.inf
            if use_b and comp[node] and not math.isnan(bup[a, node]):
                last = bup[a, node]
        nxt = np.inf
        for m in range(n - 1, -1, -1):
            node = i + m * st
            g = gvals[a, m]
            if comp[node]:
                nxt = g
            if nxt < np.inf:
                val = w[a] * (nxt - g)
                if val < v[node]:
                    v[node] = val
            if use_b and comp[node] and not math.isnan(bdn[a, node]):
                nxt = bdn[a, node]


@njit(cache=True)
def _pass_plain(v, b, gvals, w, n, N, stride):
    st = stride[b]
    step = w[b] * (gvals[b, 1] - gvals[b, 0])
    for i in range(N):
        if not _line_start(i, st, n):
            continue
        for m in range(1, n):
            node = i + m * st
            cand = v[node - st] + step
            if cand < v[node]:
                v[node] = cand
        for m in range(n - 2, -1, -1):
            node = i + m * st
            cand = v[node + st] + step
            if cand < v[node]:
                v[node] = cand


@njit(cache=True)
def _distance_transform(comp, bup, bdn, has_b, gvals, w, n, k, N, stride, cmd_nodes, out_row, v, best):
    for i in range(N):
        best[i] = np.inf
    any_b = False
    for a in range(k):
        if has_b[a]:
            any_b = True
    for a in range(k):
        if any_b and not has_b[a]:
            continue
        if not any_b and a > 0:
            break
        _pass_boundary(v, comp, bup, bdn, a, gvals, w, n, N, stride, has_b[a])
        for b in range(k):
            if b != a:
                _pass_plain(v, b, gvals, w, n, N, stride)
        for i in range(N):
            if v[i] < best[i]:
                best[i] = v[i]
    for c in range(cmd_nodes.shape[0]):
        out_row[c] = best[cmd_nodes[c]]


@njit(cache=True)
def _component(free, open_idx, n, k, N, stride, comp, queue):
    for i in range(N):
        comp[i] = False
    comp[open_idx] = True
    queue[0] = open_idx
    head = 0
    tail = 1
    while head < tail:
        i = queue[head]
        head += 1
        for a in range(k):
            ia = (i // stride[a]) % n
            for dirn in (-1, 1):
                if 0 <= ia + dirn < n:
                    j = i + dirn * stride[a]
                    if free[j] and not comp[j]:
                        comp[j] = True
                        queue[tail] = j
                        tail += 1


@njit(cache=True)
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


@njit(cache=True)
def _pose_freeset(types, d, phi, gvals, adm, open_idx, circ, ell, cap, verts, offs, L, r_link,
                  palm, x, y, theta, iters, far_ok, N, stride, nodes, segs, reach, total_reach,
                  status, col, free, comp, queue, bup, bdn, has_b, th, seg):
    """Free component and boundary points at one pose.

    Returns 0 (infeasible), 1 (feasible, object within reach) or 2 (feasible, object out
    of every link's reach: the result is the same for all such poses).
    """
    k = types.shape[0]
    n = gvals.shape[1]
    c = math.cos(theta)
    s = math.sin(theta)
    bound = L + r_link
    if _seg_penetrates(0.0, 0.0, palm, 0.0, x, y, c, s, circ, ell, cap, verts, offs, bound, r_link):
        return 0
    far = math.hypot(x, y) >= total_reach + bound
    if far and far_ok:
        return 2
    for lev in range(k):
        width = n ** (lev + 1)
        sub = stride[lev]
        for pre in range(width):
            if far:
                status[lev, pre] = 3
                continue
            if lev > 0:
                ps = status[lev - 1, pre // n]
                if ps == 2 or ps == 3:
                    status[lev, pre] = ps
                    continue
            node = pre * sub
            ax = segs[node, lev, 0]
            ay = segs[node, lev, 1]
            bx = segs[node, lev, 2]
            by = segs[node, lev, 3]
            if _seg_penetrates(ax, ay, bx, by, x, y, c, s, circ, ell, cap, verts, offs, bound, r_link):
                status[lev, pre] = 2
            elif lev < k - 1 and math.hypot(bx - x, by - y) >= bound + reach[lev]:
                status[lev, pre] = 3
            else:
                status[lev, pre] = 1
    for i in range(N):
        col[i] = status[k - 1, i] == 2
        free[i] = adm[i] and not col[i]
    if not free[open_idx]:
        return 0
    _component(free, open_idx, n, k, N, stride, comp, queue)
    for a in range(k):
        has_b[a] = False
        for i in range(N):
            bup[a, i] = np.nan
            bdn[a, i] = np.nan
    if far:
        return 2
    for i in range(N):
        if not comp[i]:
            continue
        for a in range(k):
            ia = (i // stride[a]) % n
            for dirn in (-1, 1):
                if not (0 <= ia + dirn < n):
                    continue
                j = i + dirn * stride[a]
                if not (adm[j] and col[j]):
                    continue
                for q in range(k):
                    th[q] = nodes[i, q]
                base = gvals[a, ia]
                step = gvals[a, ia + dirn] - base
                lo = 0.0
                hi = 1.0
                for _ in range(iters):
                    mid = 0.5 * (lo + hi)
                    th[a] = base + mid * step
                    _fk(types, d, phi, th, seg)
                    hit = False
                    for lk in range(a, k):
                        if _seg_penetrates(seg[lk, 0], seg[lk, 1], seg[lk, 2], seg[lk, 3],
                                           x, y, c, s, circ, ell, cap, verts, offs, bound, r_link):
                            hit = True
                            break
                    if hit:
                        hi = mid
                    else:
                        lo = mid
                if dirn > 0:
                    bup[a, i] = base + lo * step
                else:
                    bdn[a, i] = base + lo * step
                has_b[a] = True
    return 1


@njit(cache=True)
def finger_energy_table(types, d, phi, gvals, w, adm, open_idx, circ, ell, cap, verts, offs,
                        L, r_link, palm, poses, cmd_nodes, iters):
    """Energy table of one finger for a list of object poses.

    Parameters
    ----------
    types : (k,) int64
        0 = R, 1 = P, base to tip.
    d, phi : (k,) float64
        Link lengths (m) and offsets (rad).
    gvals : (k, n) float64
        Grid values per joint; w : (k,) energy weights (J per rad or per m).
    adm : (n**k,) bool
        Palm admissibility per node; ``open_idx`` the flat index of θ_open.
    circ, ell, cap, verts, offs
        The packed object (see :func:`handopt.model.geometry.pack_shape`); ``L`` its
        characteristic length (bounding radius about its centroid).
    r_link, palm : float
        Link radius and palm width (m); the palm is the segment (0,0)–(palm,0).
    poses : (P, 3) float64
        Object poses in the finger frame (x, y, θ).
    cmd_nodes : (C,) int64
        Flat node indices of the commands wanted.
    iters : int
        Bisection steps per boundary edge.

    Returns
    -------
    E : (P, C) float64
        Settled finger energy (J); +inf where the pose is infeasible for this finger.
    feasible : (P,) bool
        False where the object overlaps the palm or the open configuration.
    """
    k = types.shape[0]
    n = gvals.shape[1]
    N, stride, nodes, segs, reach, total_reach = _prepare(types, d, phi, gvals)
    P = poses.shape[0]
    C = cmd_nodes.shape[0]
    E = np.empty((P, C))
    feasible = np.zeros(P, dtype=np.bool_)
    status = np.zeros((k, N), dtype=np.int8)  # 1 free, 2 penetrating, 3 subtree out of reach
    col = np.zeros(N, dtype=np.bool_)
    free = np.zeros(N, dtype=np.bool_)
    comp = np.zeros(N, dtype=np.bool_)
    queue = np.empty(N, dtype=np.int64)
    bup = np.empty((k, N))
    bdn = np.empty((k, N))
    has_b = np.zeros(k, dtype=np.bool_)
    v = np.empty(N)
    best = np.empty(N)
    th = np.empty(k)
    seg = np.empty((k, 4))
    untouched = np.empty(C)
    have_untouched = False
    for p in range(P):
        kind = _pose_freeset(types, d, phi, gvals, adm, open_idx, circ, ell, cap, verts, offs, L,
                             r_link, palm, poses[p, 0], poses[p, 1], poses[p, 2], iters, have_untouched,
                             N, stride, nodes, segs, reach, total_reach, status, col, free, comp,
                             queue, bup, bdn, has_b, th, seg)
        if kind == 0:
            E[p, :] = np.inf
            continue
        feasible[p] = True
        if kind == 2 and have_untouched:
            E[p, :] = untouched
            continue
        _distance_transform(comp, bup, bdn, has_b, gvals, w, n, k, N, stride, cmd_nodes, E[p], v, best)
        if kind == 2:
            untouched[:] = E[p]
            have_untouched = True
    return E, feasible


@njit(cache=True)
def finger_sources(types, d, phi, gvals, adm, open_idx, circ, ell, cap, verts, offs, L, r_link,
                   palm, pose, iters):
    """The configurations a finger can settle in at one pose (finger frame).

    Returns
    -------
    feasible : bool
    sources : (m, k) float64
        Nodes of the free component and the boundary points; the settled configuration
        for command c is the source minimising U(θ; c).
    """
    k = types.shape[0]
    N, stride, nodes, segs, reach, total_reach = _prepare(types, d, phi, gvals)
    status = np.zeros((k, N), dtype=np.int8)
    col = np.zeros(N, dtype=np.bool_)
    free = np.zeros(N, dtype=np.bool_)
    comp = np.zeros(N, dtype=np.bool_)
    queue = np.empty(N, dtype=np.int64)
    bup = np.empty((k, N))
    bdn = np.empty((k, N))
    has_b = np.zeros(k, dtype=np.bool_)
    th = np.empty(k)
    seg = np.empty((k, 4))
    kind = _pose_freeset(types, d, phi, gvals, adm, open_idx, circ, ell, cap, verts, offs, L, r_link,
                         palm, pose[0], pose[1], pose[2], iters, False, N, stride, nodes, segs, reach,
                         total_reach, status, col, free, comp, queue, bup, bdn, has_b, th, seg)
    if kind == 0:
        return False, np.empty((0, k))
    m = 0
    for i in range(N):
        if comp[i]:
            m += 1
            for a in range(k):
                if not math.isnan(bup[a, i]):
                    m += 1
                if not math.isnan(bdn[a, i]):
                    m += 1
    out = np.empty((m, k))
    r = 0
    for i in range(N):
        if comp[i]:
            out[r] = nodes[i]
            r += 1
            for a in range(k):
                for b in (bup[a, i], bdn[a, i]):
                    if not math.isnan(b):
                        out[r] = nodes[i]
                        out[r, a] = b
                        r += 1
    return True, out
