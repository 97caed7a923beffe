"""Exact pose gradients of a finger's settled energy, for every grid node as command.

For one finger (its own frame, docs/model.md §3–4) at object pose q, every command c
settles on the source s minimising U(s; c) over the free component's nodes and the
boundary points (see :mod:`handopt.families.serial.kernels.freeset`). By the envelope
theorem ∂E_f/∂q is 0 on a free node, and on the boundary point b of the edge i → j along
joint axis a (direction ``dirn``)

    ∂E_f/∂q = w_a · sign(b − c_a) · ∂b/∂q,   ∂b/∂q = −(∂g/∂q) / (∂g/∂θ_a),

where g is the signed clearance of the touching link at b. A boundary point can be the
minimiser only for commands at or beyond j along a (closer ones settle on node i), so
sign(b − c_a) = −dirn. ∂g is the clearance's gradient with respect to the touching
link's end points, (1 − t)·n and t·n from the witness parameter t and the contact normal
n (:mod:`handopt.families.serial.kernels.witness`), chained with how θ_a and q move those
ends. Where an ellipse is nearest, the end-point gradient is taken by central
differences of the exact distance with a step of :data:`H_WITNESS` instead.

Only the lowest boundary point into a penetrating node j can be a minimiser (all of them
propagate from j alike), so each such node is one source. A labelled distance transform
carries, for every node, which source it settles on; ties in value take the lower label
(free nodes first, then the boundary sources by their node j; into one j, the lower edge
slot of :func:`handopt.families.serial.kernels.gridgraph._neighbours`).
"""
from __future__ import annotations

import math

import numpy as np

from handopt.families.serial.kernels.boundary import R_JOINT, _edge_into, _edge_links, _link_direction
from handopt.families.serial.kernels.collide import _collide, _live_prefixes, _prepare, _reachable
from handopt.families.serial.kernels.geometry import shape_segment_distance
from handopt.families.serial.kernels.gridgraph import _component_edges, _neighbours
from handopt.families.serial.kernels.segments import pt_seg_dist
from handopt.families.serial.kernels.sources import _best_edge_into, _pass_labels
from handopt.families.serial.kernels.witness import segment_witness
from handopt.jit import kernel, nrt_free

__all__ = ["finger_gradient_sets", "H_WITNESS"]

#: metres: the step of the end-point differences next to ellipses (truncation
#: ~h²/r_link², rounding ~1e-15/h of the ellipse distance: ~1e-8 relative)
H_WITNESS = 1e-7


@nrt_free
def _clearance(ax, ay, bx, by, x, y, c, s, circ, ell, cap, verts, offs):
    """Distance (m) from the segment AB (finger frame) to the object at (x, y, θ)."""
    ox0 = c * (ax - x) + s * (ay - y)
    oy0 = -s * (ax - x) + c * (ay - y)
    ox1 = c * (bx - x) + s * (by - y)
    oy1 = -s * (bx - x) + c * (by - y)
    return shape_segment_distance(circ, ell, cap, verts, offs, ox0, oy0, ox1, oy1, 0.0, False)


@nrt_free
def _link_gradient(ax, ay, bx, by, x, y, c, s, circ, ell, cap, verts, offs, wk):
    """Clearance gradient of link AB (finger frame): ∂d/∂(ax, ay, bx, by) into ``wk[3:7]``
    (finger frame), from the witness, or by central differences of the exact distance
    (step :data:`H_WITNESS`) where an ellipse is nearest. Returns the distance (m)."""
    ox0 = c * (ax - x) + s * (ay - y)
    oy0 = -s * (ax - x) + c * (ay - y)
    ox1 = c * (bx - x) + s * (by - y)
    oy1 = -s * (bx - x) + c * (by - y)
    d, ok = segment_witness(circ, ell, cap, verts, offs, ox0, oy0, ox1, oy1, wk)
    if ok:  # object frame → finger frame: rotate by +θ
        for q in range(3, 7, 2):
            gx = wk[q]
            gy = wk[q + 1]
            wk[q] = c * gx - s * gy
            wk[q + 1] = s * gx + c * gy
        return d
    h = H_WITNESS
    wk[3] = (_clearance(ax + h, ay, bx, by, x, y, c, s, circ, ell, cap, verts, offs)
             - _clearance(ax - h, ay, bx, by, x, y, c, s, circ, ell, cap, verts, offs)) / (2.0 * h)
    wk[4] = (_clearance(ax, ay + h, bx, by, x, y, c, s, circ, ell, cap, verts, offs)
             - _clearance(ax, ay - h, bx, by, x, y, c, s, circ, ell, cap, verts, offs)) / (2.0 * h)
    wk[5] = (_clearance(ax, ay, bx + h, by, x, y, c, s, circ, ell, cap, verts, offs)
             - _clearance(ax, ay, bx - h, by, x, y, c, s, circ, ell, cap, verts, offs)) / (2.0 * h)
    wk[6] = (_clearance(ax, ay, bx, by + h, x, y, c, s, circ, ell, cap, verts, offs)
             - _clearance(ax, ay, bx, by - h, x, y, c, s, circ, ell, cap, verts, offs)) / (2.0 * h)
    return d


@nrt_free
def _edge_gradient(types, gvals, segs, stride, w, i, a, dirn, b, x, y, c, s, circ, ell, cap, verts, offs,
                   bound, r_link, seg, wk, out):
    """∂E_f/∂q (finger frame: J/m, J/m, J/rad) of the boundary point b on edge (i, a, dirn)
    into ``out`` (3,). Zero when the touching link's clearance does not change with θ_a
    (a tangential crossing, of measure zero). ``wk`` (14,) is workspace."""
    k = types.shape[0]
    n = gvals.shape[1]
    seg0 = segs[i]
    ia = (i // stride[a]) % n
    rot = types[a] == R_JOINT
    ux = 0.0
    uy = 0.0
    if not rot:
        ux, uy = _link_direction(seg0, a)
    _edge_links(seg0, a, k, rot, ux, uy, b - gvals[a, ia], seg)
    # the touching link: the nearest of those the joint moves. At b it is within the
    # bisection's tolerance of contact, so a link whose core is farther than L + 2·r_link
    # from the object's centre is not it (the margin r_link is far above that tolerance).
    best = np.inf
    lt = a
    for lk in range(a, k):
        far = pt_seg_dist(x, y, seg[lk, 0], seg[lk, 1], seg[lk, 2], seg[lk, 3]) > bound + r_link
        if far and not (lk == k - 1 and best == np.inf):  # (never all of them: be safe)
            continue
        g = _link_gradient(seg[lk, 0], seg[lk, 1], seg[lk, 2], seg[lk, 3], x, y, c, s, circ, ell, cap, verts, offs,
                           wk)
        if g < best:
            best = g
            lt = lk
            for q in range(3, 7):
                wk[q + 7] = wk[q]  # the best link's gradient, in wk[10:14]
    ax = seg[lt, 0]
    ay = seg[lt, 1]
    bx = seg[lt, 2]
    by = seg[lt, 3]
    gax = wk[10]
    gay = wk[11]
    gbx = wk[12]
    gby = wk[13]
    # how θ_a moves the end points: about joint a (R), or along link a (P: link a
    # stretches, so only its far end moves; the links after it shift)
    if rot:
        jx = seg[a, 0]
        jy = seg[a, 1]
        g_th = gax * -(ay - jy) + gay * (ax - jx) + gbx * -(by - jy) + gby * (bx - jx)
    elif lt == a:
        g_th = gbx * ux + gby * uy
    else:
        g_th = (gax + gbx) * ux + (gay + gby) * uy
    # the object moving by dq is the links moving by −dq relative to it
    g_x = -(gax + gbx)
    g_y = -(gay + gby)
    g_t = gax * (ay - y) - gay * (ax - x) + gbx * (by - y) - gby * (bx - x)
    if g_th == 0.0:
        out[0] = 0.0
        out[1] = 0.0
        out[2] = 0.0
        return
    f = w[a] * -dirn * -1.0 / g_th
    out[0] = f * g_x
    out[1] = f * g_y
    out[2] = f * g_t


@nrt_free
def _same_settling(adm_g, adm_h, col, comp, prev, nb, N):
    """Does a set with admissibility ``adm_g`` and free component ``comp`` settle every
    node as the set ``adm_h`` with component ``prev`` did at the same pose? Yes when the
    components are equal and no node the two admit differently is a penetrating node next
    to the component (only those are sources): the sources, and so the labelled
    transform, are then the same."""
    for i in range(N):
        if comp[i] != prev[i]:
            return False
    for j in range(N):
        if adm_g[j] != adm_h[j] and col[j]:
            for e in range(nb.shape[1]):
                i = nb[j, e]
                if i >= 0 and comp[i]:
                    return False
    return True


@kernel(inline="always")
def _settled_block(cmd_nodes, c0, C, lab, v, used, zero_row, node_row, energy, base):
    """One set's (pose, command) entries: the gradient row each wanted command node
    settles with (its source's, or ``zero_row`` on a free node) and its energy."""
    for cc in range(C):
        node = cmd_nodes[c0 + cc]
        lb = lab[node]
        node_row[base + cc] = zero_row if lb < 0 else used[lb]
        energy[base + cc] = v[node]


@kernel
def finger_gradient_sets(types, d, phi, gvals, w, adms, opens, circ, ell, cap, verts, offs, L, r_link,
                         poses, rowmap, cmd_nodes, cmd_off, iters):
    """Distinct ∂E_f/∂q over every command node, each requested node's row and energy,
    per pose, for several palm-admissible sets of one finger geometry at once.

    The palm only removes nodes, so the collision tests, boundary points and their
    gradients at a pose are computed once for every set; the free component, the sources
    and the labelled transform are per set, and a set whose component and sources equal
    the last computed set's at that pose takes its rows (they are the same).

    Parameters
    ----------
    types, d, phi, gvals, w, circ … offs, L, r_link, iters
        As :func:`handopt.families.serial.energy_tables.finger_energy_table` (the palm test
        is the caller's).
    adms : (G, N) bool
        Palm admissibility per node of each set; ``opens`` (G,) their θ_open indices.
    poses : (P, 3) float64
        Object poses in the finger frame.
    rowmap : (G, P) int64
        Row of pose p in set g's output (0 … R_g − 1), −1 when set g does not need it.
    cmd_nodes, cmd_off
        Set g's wanted command nodes are ``cmd_nodes[cmd_off[g]:cmd_off[g + 1]]`` (C_g).

    Returns
    -------
    feasible : (ΣR_g,) bool
        Set g's rows follow those of the sets before it; False where the object overlaps
        the open configuration.
    offsets : (ΣR_g + 1,) int64
        Row r's distinct gradients are ``grads[offsets[r]:offsets[r + 1]]``; the first is
        the zero gradient of the free nodes.
    grads : (M, 3) float64
        ∂E_f/∂q in the finger frame (J/m, J/m, J/rad).
    node_row : (Σ R_g·C_g,) int64
        Set g's (R_g, C_g) block, row-major, after the sets before it: the row of
        ``grads`` each wanted node settles with, −1 where infeasible.
    energy : (Σ R_g·C_g,) float64
        The same block of settled energies (J), +inf where infeasible.
    """
    k = types.shape[0]
    n = gvals.shape[1]
    G = adms.shape[0]
    N, stride, nodes, segs, reach, total_reach = _prepare(types, d, phi, gvals)
    P = poses.shape[0]
    K2 = 2 * k
    R = np.zeros(G, dtype=np.int64)
    for g in range(G):
        for p in range(P):
            if rowmap[g, p] >= 0:
                R[g] += 1
    row_off = np.zeros(G + 1, dtype=np.int64)
    out_off = np.zeros(G + 1, dtype=np.int64)
    for g in range(G):
        row_off[g + 1] = row_off[g] + R[g]
        out_off[g + 1] = out_off[g] + R[g] * (cmd_off[g + 1] - cmd_off[g])
    S = row_off[G]
    status = np.zeros((k, N), dtype=np.int8)
    col = np.zeros(N, dtype=np.bool_)
    free = np.zeros(N, dtype=np.bool_)
    comp = np.zeros(N, dtype=np.bool_)
    queue = np.empty(N, dtype=np.int64)
    edges = np.empty((1, 3), dtype=np.int64)  # (the component's edges are not listed here)
    v = np.empty(N)
    lab = np.empty(N, dtype=np.int64)
    used = np.full(N, -1, dtype=np.int64)  # source node → its row (this pose and set), −1 unused
    bj = np.empty(N)  # the best boundary point into a penetrating node, and its edge slot
    ej = np.zeros(N, dtype=np.int64)
    bc = np.empty((N, K2))  # per pose, shared by the sets: refined boundary points …
    bstamp = np.zeros((N, K2), dtype=np.int64)
    gc = np.empty((N, K2, 3))  # … and their gradients
    gstamp = np.zeros((N, K2), dtype=np.int64)
    seg = np.empty((k, 4))
    wact = np.empty((N, K2, k), dtype=np.bool_)  # per pose, shared by the sets: isolated brackets
    wlip = np.empty((N, K2, k))
    wf = np.empty((N, K2, 6))
    fstamp = np.zeros((N, K2), dtype=np.int64)
    gout = np.empty(3)
    wk = np.empty(14)
    prev = np.zeros(N, dtype=np.bool_)  # the component of the last set computed at this pose
    nb = _neighbours(n, k, N, stride)
    live = _live_prefixes(_reachable(adms, opens, nb, N), k, n, N, stride)
    bound = L + r_link
    feasible = np.zeros(S, dtype=np.bool_)
    offsets = np.zeros(S + 1, dtype=np.int64)
    node_row = np.full(out_off[G], -1, dtype=np.int64)
    energy = np.full(out_off[G], np.inf)
    grads = np.empty((max(16, 4 * S), 3))
    starts = np.full(S, -1, dtype=np.int64)  # rows are written pose by pose: each row's first grad
    counts = np.zeros(S, dtype=np.int64)
    M = 0
    for p in range(P):
        wanted = False
        for g in range(G):
            if rowmap[g, p] >= 0:
                wanted = True
        if not wanted:
            continue
        stamp = p + 1
        x = poses[p, 0]
        y = poses[p, 1]
        c = math.cos(poses[p, 2])
        s = math.sin(poses[p, 2])
        _collide(types, d, phi, gvals, circ, ell, cap, verts, offs, L, r_link, x, y, c, s, N, stride,
                 segs, reach, total_reach, live, status, col)
        gl = -1  # the last set computed at this pose, its slot and zero-gradient row
        sl = -1
        zero_row = -1
        for g in range(G):
            r = rowmap[g, p]
            if r < 0:
                continue
            slot = row_off[g] + r
            ok, _ = _component_edges(adms[g], opens[g], col, nb, N, free, comp, queue, edges, False)
            starts[slot] = M
            if not ok:
                continue
            feasible[slot] = True
            C = cmd_off[g + 1] - cmd_off[g]
            base = out_off[g] + r * C
            if gl >= 0 and _same_settling(adms[g], adms[gl], col, comp, prev, nb, N):
                # v, lab and used are still set gl's: share its rows
                starts[slot] = starts[sl]
                counts[slot] = counts[sl]
                _settled_block(cmd_nodes, cmd_off[g], C, lab, v, used, zero_row, node_row, energy, base)
                continue
            for i in range(N):
                v[i] = 0.0 if comp[i] else np.inf
                lab[i] = -1
            for j in range(N):
                if col[j] and adms[g, j]:
                    e, b = _best_edge_into(j, comp, types, gvals, segs, stride, nb, nodes, w, x, y, c, s, circ, ell,
                                           cap, verts, offs, bound, r_link, iters, seg, wact, wlip, wf, fstamp, bc,
                                           bstamp, stamp)
                    if e >= 0:
                        ej[j] = e
                        bj[j] = b
                        a = e // 2
                        v[j] = w[a] * abs(nodes[j, a] - b)
                        lab[j] = j
            for ax in range(k):
                _pass_labels(v, lab, ax, gvals, w, n, N, stride)
            # rows: the zero gradient, then every boundary point some node settles on, by node
            nused = 0
            for i in range(N):
                used[i] = -1
            for i in range(N):
                if lab[i] >= 0 and used[lab[i]] < 0:
                    used[lab[i]] = 0
                    nused += 1
            if M + 1 + nused > grads.shape[0]:
                bigger = np.empty((max(2 * grads.shape[0], M + 1 + nused), 3))
                bigger[:M] = grads[:M]
                grads = bigger
            grads[M, 0] = 0.0
            grads[M, 1] = 0.0
            grads[M, 2] = 0.0
            zero_row = M
            M += 1
            for j in range(N):
                if used[j] < 0:
                    continue
                e = ej[j]
                if gstamp[j, e] != stamp:
                    i, a, dirn = _edge_into(nb, j, e)
                    _edge_gradient(types, gvals, segs, stride, w, i, a, dirn, bj[j], x, y, c, s, circ, ell, cap,
                                   verts, offs, bound, r_link, seg, wk, gout)
                    gc[j, e, 0] = gout[0]
                    gc[j, e, 1] = gout[1]
                    gc[j, e, 2] = gout[2]
                    gstamp[j, e] = stamp
                grads[M, 0] = gc[j, e, 0]
                grads[M, 1] = gc[j, e, 1]
                grads[M, 2] = gc[j, e, 2]
                used[j] = M
                M += 1
            _settled_block(cmd_nodes, cmd_off[g], C, lab, v, used, zero_row, node_row, energy, base)
            counts[slot] = M - starts[slot]
            gl = g
            sl = slot
            for i in range(N):
                prev[i] = comp[i]
    # the rows in slot order (they were written in pose order; a shared block is copied
    # to each slot that takes it)
    total = 0
    for slot in range(S):
        if starts[slot] >= 0:
            total += counts[slot]
    out = np.empty((total, 3))
    m = 0
    for slot in range(S):
        offsets[slot] = m
        if starts[slot] < 0:
            continue
        shift = m - starts[slot]
        for q in range(counts[slot]):
            out[m + q] = grads[starts[slot] + q]
        m += counts[slot]
        g = 0
        while slot >= row_off[g + 1]:
            g += 1
        C = cmd_off[g + 1] - cmd_off[g]
        base = out_off[g] + (slot - row_off[g]) * C
        for cc in range(C):
            if node_row[base + cc] >= 0:
                node_row[base + cc] += shift
    offsets[S] = m
    return feasible, offsets, out, node_row, energy
