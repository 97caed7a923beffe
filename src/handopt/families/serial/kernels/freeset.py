"""The finger energy kernel: free sets, sub-cell boundaries and energy tables.

For one finger (in its own frame, docs/model.md §3–4) and a list of object poses, computes
for every pose and every requested command node

    E_f(c; q) = min { U(θ; c) : θ ∈ F(q) ∪ B(q) },   U(θ; c) = Σ_j w_j |θ_j − c_j|,

where F(q) is the grid component containing θ_open of configurations that are palm-
admissible and do not penetrate the object, and B(q) are the boundary points: along every
grid edge from a node of F(q) to a palm-admissible neighbour that penetrates the object,
the last free point found by ``iters`` bisection steps on the penetration predicate.

The minimum over F is a weighted-L1 distance transform over the grid (separable passes,
:mod:`handopt.families.serial.kernels.gridgraph`); the boundary points come from
:mod:`handopt.families.serial.kernels.boundary`, which refines only the edges into a node
that can give that node's lowest source.
Commands are grid nodes, so a boundary point b on the edge i → j along axis a can beat
node i only for commands c beyond j, where U(b; c) = w_a·|θ_j,a − b| + U(j; c): b is
exactly a source at node j with that initial value, and F ∪ B is one transform with
initial values. With few commands, an edge is bisected only when
U(i; c) − w_a·min(|c_a − θ_i,a|, h_a) is below the current minimum for some sampled
command; the skipped points cannot be lower.

The palm only removes nodes, so one finger geometry's tables for several palm widths
(several admissible sets) share the collision tests (:mod:`handopt.families.serial.kernels.collide`) and
boundary points of every pose.
"""
from __future__ import annotations

import math

import numpy as np

from handopt.families.serial.kernels.boundary import (
    _bisect,
    _boundary_value,
    _sources_at,
)
from handopt.families.serial.kernels.collide import (
    _collide,
    _live_prefixes,
    _prepare,
    _reachable,
    _seg_penetrates,
)
from handopt.families.serial.kernels.gridgraph import (
    _component_edges,
    _neighbours,
    _sources,
    _transform,
)
from handopt.families.serial.kernels.palm_lanes import (
    LANES,
    _lane_rows,
    _row_span,
    _touched,
)
from handopt.jit import kernel

__all__ = ["finger_energy_tables", "finger_sources"]


@kernel
def finger_energy_tables(types, d, phi, gvals, w, adms, opens, circ, ell, cap, verts, offs, L, r_link,
                         palm, poses, rowmap, cmd_nodes, cmd_off, out_off, iters, bisect_all):
    """Energy tables of one finger geometry for several palm-admissible sets at once.

    The palm only removes nodes, so collisions and boundary points are computed once per
    pose for every set. With ``bisect_all`` and several sets, one masked search finds
    every set's free component and boundary edges (:func:`_lane_rows`); the transform
    is per set.

    Parameters
    ----------
    types, d, phi, gvals, w, circ … L, r_link, palm, iters
        As :func:`handopt.families.serial.energy_tables.finger_energy_table`.
    adms : (G, n**k) bool
        Palm admissibility per node of each set; ``opens`` (G,) their θ_open indices.
    poses : (P, 3) float64
        Object poses in the finger frame.
    rowmap : (G, P) int64
        Row of pose p in set g's table, −1 when set g does not need the pose.
    cmd_nodes : (sum C_g,) int64
        Command nodes of every set, concatenated; set g's are ``cmd_off[g]:cmd_off[g+1]``.
    out_off : (G + 1,) int64
        Offsets of the sets' tables in the flat output (R_g · C_g values each).
    bisect_all : bool
        See :func:`handopt.families.serial.energy_tables.finger_energy_table` (one choice
        for all sets).

    Returns
    -------
    E : (out_off[G],) float64
        Set g's table (R_g, C_g), row-major, at ``out_off[g]``.
    feasible : (sum R_g,) bool
        Set g's R_g rows follow those of the sets before it; see
        :func:`handopt.families.serial.energy_tables.finger_energy_table`.
    """
    k = types.shape[0]
    n = gvals.shape[1]
    G = adms.shape[0]
    N, stride, nodes, segs, reach, total_reach = _prepare(types, d, phi, gvals)
    P = poses.shape[0]
    rows = np.zeros(G, dtype=np.int64)
    for g in range(G):
        for p in range(P):
            if rowmap[g, p] >= 0:
                rows[g] += 1
    feas_off = np.zeros(G + 1, dtype=np.int64)
    for g in range(G):
        feas_off[g + 1] = feas_off[g] + rows[g]
    E = np.empty(out_off[G])
    feasible = np.zeros(feas_off[G], dtype=np.bool_)
    status = np.zeros((k, N), dtype=np.int8)  # 1 free, 2 penetrating, 3 subtree out of reach or never admissible
    col = np.zeros(N, dtype=np.bool_)
    free = np.zeros(N, dtype=np.bool_)
    comp = np.zeros(N, dtype=np.bool_)
    queue = np.empty(N, dtype=np.int64)
    edges = np.empty((2 * k * N, 3), dtype=np.int64)
    v1 = np.empty((1, N))
    v = v1[0]
    cbit = np.zeros(N, dtype=np.int64)
    one = v1.shape[0]  # 1, typed int64: a literal 1 would compile _sources_at a second time
    seg = np.empty((k, 4))
    wact = np.empty((2 * k, k), dtype=np.bool_)
    wlip = np.empty((2 * k, k))
    wf = np.empty((2 * k, 6))
    wb = np.empty((2 * k, 2), dtype=np.int64)
    active = np.empty(k, dtype=np.bool_)
    lip = np.empty(k)
    Ctot = cmd_nodes.shape[0]
    cmdv = np.empty((Ctot, k))
    for cc in range(Ctot):
        cmdv[cc] = nodes[cmd_nodes[cc]]
    h = np.empty(k)
    for a in range(k):
        h[a] = abs(gvals[a, 1] - gvals[a, 0])
    bound = L + r_link
    untouched = np.empty(Ctot)
    have_untouched = np.zeros(G, dtype=np.bool_)
    nb = _neighbours(n, k, N, stride)
    live = _live_prefixes(_reachable(adms, opens, nb, N), k, n, N, stride)
    cu = np.empty((2, k, N))
    cs = np.full((2, k, N), -1, dtype=np.int64)
    nch = (G + LANES - 1) // LANES
    admbits = np.zeros((nch, N), dtype=np.int64)
    for g in range(G):
        for i in range(N):
            if adms[g, i]:
                admbits[g // LANES, i] |= np.int64(1) << (g % LANES)
    V = np.empty((min(G, LANES), N))
    cmask = np.zeros(N, dtype=np.int64)
    inq = np.zeros(N, dtype=np.bool_)
    for p in range(P):
        wanted = False
        all_far_ready = True
        for g in range(G):
            if rowmap[g, p] >= 0:
                wanted = True
                if not have_untouched[g]:
                    all_far_ready = False
        if not wanted:
            continue
        x = poses[p, 0]
        y = poses[p, 1]
        c = math.cos(poses[p, 2])
        s = math.sin(poses[p, 2])
        blocked = palm >= 0.0 and _seg_penetrates(0.0, 0.0, palm, 0.0, x, y, c, s, circ, ell, cap, verts,
                                                  offs, bound, r_link)
        far = math.hypot(x, y) >= total_reach + bound
        if not blocked and not (far and all_far_ready):
            far = _collide(types, d, phi, gvals, circ, ell, cap, verts, offs, L, r_link, x, y, c, s, N, stride,
                           segs, reach, total_reach, live, status, col)
            if not far:
                # within reach yet touching no reachable node (about 1 pose in 10): the
                # rows are the untouched ones, exactly, since no source changes
                far = True
                for i in range(N):
                    if col[i]:
                        far = False
                        break
            if bisect_all and G > 1 and not (far and all_far_ready):  # (one set: the plain path is leaner)
                for g0 in range(0, G, LANES):
                    g1 = min(G, g0 + LANES)
                    _lane_rows(p, g0, g1, rowmap, opens, admbits[g0 // LANES], col, far, nb, N, V, cmask, queue,
                               inq, types, gvals, segs, stride, x, y, c, s, circ, ell, cap, verts, offs,
                               bound, r_link, iters, seg, wact, wlip, wf, wb, w, nodes, n, k, cmd_nodes, cmd_off,
                               out_off, feas_off, E, feasible)
                    if far:
                        for g in range(g0, g1):
                            r = rowmap[g, p]
                            if r >= 0 and not have_untouched[g] and feasible[feas_off[g] + r]:
                                c0, C, base = _row_span(g, r, cmd_off, out_off)
                                untouched[c0:c0 + C] = E[base:base + C]
                                have_untouched[g] = True
                continue
        for g in range(G):
            r = rowmap[g, p]
            if r < 0:
                continue
            c0, C, base = _row_span(g, r, cmd_off, out_off)
            fr = feas_off[g] + r
            if blocked:
                for cc in range(C):
                    E[base + cc] = np.inf
                continue
            if far and have_untouched[g]:
                feasible[fr] = True
                for cc in range(C):
                    E[base + cc] = untouched[c0 + cc]
                continue
            ok, m = _component_edges(adms[g], opens[g], col, nb, N, free, comp, queue, edges,
                                     not far and not bisect_all)
            if not ok:
                for cc in range(C):
                    E[base + cc] = np.inf
                continue
            feasible[fr] = True
            row = E[base:base + C]
            cn = cmd_nodes[c0:c0 + C]
            _sources(comp, N, v)
            if bisect_all and not far:
                # A boundary point b on the edge i → j (axis a) matters only to commands
                # beyond j along a (commands are grid nodes), for which
                # U(b; c) = w_a·|θ_j,a − b| + U(j; c): it is a source at j with that value.
                for i in range(N):
                    cbit[i] = 1 if comp[i] else 0
                for j in range(N):
                    if col[j] and adms[g, j] and _touched(j, cbit, 1, nb):
                        _sources_at(j, cbit, one, v1, one, types, gvals, segs, stride, nb, nodes, w, x, y, c, s,
                                    circ, ell, cap, verts, offs, bound, r_link, iters, seg, wact, wlip, wf, wb)
                _transform(v, gvals, w, n, k, N, stride, cn, row)
                continue
            _transform(v, gvals, w, n, k, N, stride, cn, row)
            if far:
                untouched[c0:c0 + C] = row
                have_untouched[g] = True
                continue
            if bisect_all:
                continue
            for e in range(m):
                i = edges[e, 0]
                a = edges[e, 1]
                dirn = edges[e, 2]
                gi = nodes[i, a]
                relevant = False
                for cc in range(C):
                    gain = (cmdv[c0 + cc, a] - gi) * dirn
                    if gain <= 0.0:
                        continue  # the command is not beyond the boundary: node i is as good
                    if gain > h[a]:
                        gain = h[a]
                    ui = 0.0
                    for q in range(k):
                        ui += w[q] * abs(nodes[i, q] - cmdv[c0 + cc, q])
                    if ui - w[a] * gain < row[cc]:
                        relevant = True
                        break
                if not relevant:
                    continue
                b = _boundary_value(cu, cs, p, types, gvals, segs, stride, i, a, dirn, x, y, c, s,
                                    circ, ell, cap, verts, offs, bound, r_link, iters, seg, active, lip)
                for cc in range(C):
                    u = w[a] * abs(b - cmdv[c0 + cc, a])
                    for q in range(k):
                        if q != a:
                            u += w[q] * abs(nodes[i, q] - cmdv[c0 + cc, q])
                    if u < row[cc]:
                        row[cc] = u
    return E, feasible


@kernel
def finger_sources(types, d, phi, gvals, adm, open_idx, circ, ell, cap, verts, offs, L, r_link,
                   palm, pose, iters):
    """The configurations a finger can settle in at one pose (finger frame).

    Returns
    -------
    feasible : bool
    sources : (m, k) float64
        Nodes of the free component and all boundary points; the settled configuration
        for command c is the source minimising U(θ; c).
    """
    k = types.shape[0]
    N, stride, nodes, segs, reach, total_reach = _prepare(types, d, phi, gvals)
    status = np.zeros((k, N), dtype=np.int8)
    col = np.zeros(N, dtype=np.bool_)
    free = np.zeros(N, dtype=np.bool_)
    comp = np.zeros(N, dtype=np.bool_)
    queue = np.empty(N, dtype=np.int64)
    edges = np.empty((2 * k * N, 3), dtype=np.int64)
    seg = np.empty((k, 4))
    active = np.empty(k, dtype=np.bool_)
    lip = np.empty(k)
    c = math.cos(pose[2])
    s = math.sin(pose[2])
    if palm >= 0.0 and _seg_penetrates(0.0, 0.0, palm, 0.0, pose[0], pose[1], c, s, circ, ell, cap, verts,
                                       offs, L + r_link, r_link):
        return False, np.empty((0, k))
    nb = _neighbours(gvals.shape[1], k, N, stride)
    live = _live_prefixes(_reachable(adm.reshape(1, N), np.array([open_idx], dtype=np.int64), nb, N), k,
                          gvals.shape[1], N, stride)
    _collide(types, d, phi, gvals, circ, ell, cap, verts, offs, L, r_link, pose[0], pose[1], c, s, N, stride,
             segs, reach, total_reach, live, status, col)
    ok, m = _component_edges(adm, open_idx, col, nb, N, free, comp, queue, edges, True)
    if not ok:
        return False, np.empty((0, k))
    n_comp = 0
    for i in range(N):
        if comp[i]:
            n_comp += 1
    out = np.empty((n_comp + m, k))
    r = 0
    for i in range(N):
        if comp[i]:
            out[r] = nodes[i]
            r += 1
    for e in range(m):
        i = edges[e, 0]
        a = edges[e, 1]
        out[r] = nodes[i]
        out[r, a] = _bisect(types, gvals, segs, stride, i, a, edges[e, 2], pose[0], pose[1], c, s,
                            circ, ell, cap, verts, offs, L + r_link, r_link, iters, seg, active, lip)
        r += 1
    return True, out
