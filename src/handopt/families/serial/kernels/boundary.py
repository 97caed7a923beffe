"""Sub-cell boundary points of a finger's free set along the joint-grid edges.

On a grid edge from a free node toward a neighbour that penetrates the object, only the
edge's joint moves, so the links after it move rigidly; the boundary point is the last free
value of that joint, found by a few bisection steps on the penetration predicate (a step
whose outcome a Lipschitz bound from an earlier one already fixes is not evaluated, so the
bracket is that of plain bisection), then safeguarded regula falsi (Anderson–Björck) on
the signed clearance, to 2**-iters of the cell (docs/model.md §4).
Only the lowest of the edges into one penetrating node matters to the energy tables, so
:func:`_sources_at` refines only the edges whose isolated bracket leaves them a chance
to be it. Used by :mod:`handopt.families.serial.kernels.freeset`.
"""
from __future__ import annotations

import math

import numpy as np

from handopt.families.serial.kernels.geometry import shape_segment_distance
from handopt.families.serial.kernels.segments import pt_seg_dist
from handopt.jit import kernel, nrt_free

R_JOINT = 0
P_JOINT = 1

#: Bisection steps on the penetration predicate before the regula falsi refinement; with
#: ``iters`` ≤ this the point is the free end of the bisection bracket, no clearance
#: computed.
ISOLATION_STEPS = 5


@nrt_free
def _edge_links(seg0, a, k, rot, ux, uy, u, seg):
    """Links ≥ a, ``seg`` (k, 4), when joint a moves by ``u`` (rad or m) from the node whose
    links are ``seg0``: the joints after a are fixed, so the links ≥ a move rigidly, rotated
    by u about joint a's axis (R) or shifted by u along link a's unit direction (ux, uy) (P).
    One sine and cosine per step instead of the whole chain's."""
    if rot:
        cu = math.cos(u)
        su = math.sin(u)
        px = seg0[a, 0]
        py = seg0[a, 1]
        for lk in range(a, k):
            for e in range(0, 4, 2):
                dx = seg0[lk, e] - px
                dy = seg0[lk, e + 1] - py
                seg[lk, e] = px + cu * dx - su * dy
                seg[lk, e + 1] = py + su * dx + cu * dy
    else:
        sx = u * ux
        sy = u * uy
        seg[a, 0] = seg0[a, 0]
        seg[a, 1] = seg0[a, 1]
        seg[a, 2] = seg0[a, 2] + sx
        seg[a, 3] = seg0[a, 3] + sy
        for lk in range(a + 1, k):
            for e in range(0, 4, 2):
                seg[lk, e] = seg0[lk, e] + sx
                seg[lk, e + 1] = seg0[lk, e + 1] + sy


@nrt_free
def _moving(seg, a, k, x, y, c, s, circ, ell, cap, verts, offs, bound, r_link, exact, active):
    """Signed clearance (metres) of the links ≥ a of ``seg`` that are ``active``: exact with
    ``exact``, else only a bound on the same side of 0 (below the clearance when ≥ 0,
    above it when < 0; either way a Lipschitz implication from it is sound)."""
    best = np.inf
    for lk in range(a, k):
        if not active[lk]:
            continue
        ax = seg[lk, 0]
        ay = seg[lk, 1]
        bx = seg[lk, 2]
        by = seg[lk, 3]
        far = pt_seg_dist(x, y, ax, ay, bx, by) - bound
        if far >= 0.0 and (not exact or far >= best):
            if far < best:
                best = far  # a lower bound of this link's clearance; exact enough far away
            continue
        ox0 = c * (ax - x) + s * (ay - y)
        oy0 = -s * (ax - x) + c * (ay - y)
        ox1 = c * (bx - x) + s * (by - y)
        oy1 = -s * (bx - x) + c * (by - y)
        g = shape_segment_distance(circ, ell, cap, verts, offs, ox0, oy0, ox1, oy1,
                                   0.0 if exact else r_link, not exact) - r_link
        if g < best:
            best = g
        if not exact and best < 0.0:
            return best  # this link's distance bound is above its distance
    return best


@nrt_free
def _screen(seg, a, k, x, y, c, s, circ, ell, cap, verts, offs, bound, r_link, lip, width, active):
    """Signed clearance of the active links ≥ a of ``seg``, dropping from ``active`` every
    link that cannot reach contact while joint a moves ``width`` (in units of its step):
    a link's clearance changes by at most ``lip[l]`` per unit, so one clearer than
    lip·width stays clear (the crossing is decided by the others)."""
    best = np.inf
    for lk in range(a, k):
        if not active[lk]:
            continue
        reach = lip[lk] * width * (1.0 + 1e-9) + 1e-15
        ax = seg[lk, 0]
        ay = seg[lk, 1]
        bx = seg[lk, 2]
        by = seg[lk, 3]
        if pt_seg_dist(x, y, ax, ay, bx, by) - bound > reach:
            active[lk] = False
            continue
        ox0 = c * (ax - x) + s * (ay - y)
        oy0 = -s * (ax - x) + c * (ay - y)
        ox1 = c * (bx - x) + s * (by - y)
        oy1 = -s * (bx - x) + c * (by - y)
        g = shape_segment_distance(circ, ell, cap, verts, offs, ox0, oy0, ox1, oy1, 0.0, False) - r_link
        if g > reach:
            active[lk] = False
            continue
        if g < best:
            best = g
    return best


@kernel(inline="always")
def _link_direction(seg, a):
    """(ux, uy): link a's unit direction (along which a P joint a stretches it)."""
    ln = math.hypot(seg[a, 2] - seg[a, 0], seg[a, 3] - seg[a, 1])
    return (seg[a, 2] - seg[a, 0]) / ln, (seg[a, 3] - seg[a, 1]) / ln


@kernel(inline="always")
def _edge_setup(seg0, a, k, rot, step, lip):
    """(ux, uy, lmax) of the edge along joint a: link a's unit direction (P joints), and
    ``lip[l]``, how far a point of moving link l moves per unit of the edge parameter:
    |step|·ρ for R joints (ρ its distance from joint a's axis, invariant under the
    rotation), |step| for P; lmax bounds them all, with a float margin."""
    ux = 0.0
    uy = 0.0
    if not rot:
        ux, uy = _link_direction(seg0, a)
    lmax = 0.0
    for lk in range(a, k):
        if rot:
            # sqrt, not hypot: lip only bounds, with a margin far above the rounding
            dx0 = seg0[lk, 0] - seg0[a, 0]
            dy0 = seg0[lk, 1] - seg0[a, 1]
            dx1 = seg0[lk, 2] - seg0[a, 0]
            dy1 = seg0[lk, 3] - seg0[a, 1]
            lip[lk] = abs(step) * math.sqrt(max(dx0 * dx0 + dy0 * dy0, dx1 * dx1 + dy1 * dy1))
        else:
            lip[lk] = abs(step)
        if lip[lk] > lmax:
            lmax = lip[lk]
    return ux, uy, lmax * (1.0 + 1e-9)


@kernel(inline="always")
def _edge_step(gvals, stride, n, i, a, dirn):
    """(joint a's value at node i, signed grid step toward the neighbour)."""
    ia = (i // stride[a]) % n
    base = gvals[a, ia]
    return base, gvals[a, ia + dirn] - base


@kernel(inline="always")
def _isolate(types, gvals, segs, stride, i, a, dirn, x, y, c, s, circ, ell, cap, verts, offs,
             bound, r_link, iters, seg, active, lip):
    """The bisection steps of :func:`_bisect`: returns (lo, hi, glo, ghi, ux, uy), the
    bracket of the crossing in units of the edge (lo free, hi penetrating), the clearances
    at its ends (NaN where not computed) and :func:`_edge_setup`'s direction, and leaves in
    ``active`` and ``lip`` (k,) what :func:`_refine` continues with. The boundary point lies
    in [base + lo·step, base + hi·step] whatever the refinement does."""
    k = types.shape[0]
    n = gvals.shape[1]
    seg0 = segs[i]
    base, step = _edge_step(gvals, stride, n, i, a, dirn)
    rot = types[a] == R_JOINT
    ux, uy, lmax = _edge_setup(seg0, a, k, rot, step, lip)
    for lk in range(k):
        active[lk] = True
    lo = 0.0
    hi = 1.0
    nsteps = min(iters, ISOLATION_STEPS)
    refine = nsteps < iters
    # A predicate step's bound g at t decides every later midpoint m with |g| > lmax·|m − t|
    # (plus a float margin) the same way, so that step is not evaluated. Free points lie
    # below the bracket and penetrating ones above it, so the best such point on each side
    # is one number: max of g + lmax·t over free points, min over penetrating ones.
    free_best = -np.inf
    pen_best = np.inf
    glo = np.nan
    ghi = np.nan
    for st in range(nsteps):
        mid = 0.5 * (lo + hi)
        last = refine and st == nsteps - 1
        if not last:
            if free_best - lmax * mid > 1e-15:
                lo = mid
                continue
            if pen_best - lmax * mid < -1e-15:
                hi = mid
                continue
        _edge_links(seg0, a, k, rot, ux, uy, mid * step, seg)
        if last:
            # The last step takes the exact clearance (same sign as the predicate) with the
            # screening the free end gets below, so one end of the bracket comes for free.
            # Penetrating: the screened-out links are clear, the minimum is the same with
            # all links, and the free end is screened afresh as usual.
            g = _screen(seg, a, k, x, y, c, s, circ, ell, cap, verts, offs, bound, r_link, lip,
                        0.5 * (hi - lo), active)
            if g < 0.0:
                hi = mid
                ghi = g
                for lk in range(k):
                    active[lk] = True
            else:
                lo = mid
                glo = g
        else:
            g = _moving(seg, a, k, x, y, c, s, circ, ell, cap, verts, offs, bound, r_link, False, active)
            if g < 0.0:
                hi = mid
                if g + lmax * mid < pen_best:
                    pen_best = g + lmax * mid
            else:
                lo = mid
                if g + lmax * mid > free_best:
                    free_best = g + lmax * mid
    return lo, hi, glo, ghi, ux, uy


@kernel(inline="always")
def _refine(types, gvals, segs, stride, i, a, dirn, x, y, c, s, circ, ell, cap, verts, offs,
            bound, r_link, iters, seg, active, lip, lo, hi, glo, ghi, ux, uy):
    """The regula falsi steps of :func:`_bisect` from what :func:`_isolate` returned and
    left in ``active`` and ``lip``; returns the boundary point (the joint's value, free
    side)."""
    k = types.shape[0]
    n = gvals.shape[1]
    seg0 = segs[i]
    base, step = _edge_step(gvals, stride, n, i, a, dirn)
    tol = math.ldexp(1.0, -iters)  # exactly 0.5**iters, without a pow
    if iters <= ISOLATION_STEPS:
        return base + lo * step
    rot = types[a] == R_JOINT
    if math.isnan(glo):
        _edge_links(seg0, a, k, rot, ux, uy, lo * step, seg)
        glo = _screen(seg, a, k, x, y, c, s, circ, ell, cap, verts, offs, bound, r_link, lip, hi - lo, active)
    if glo == np.inf:  # cannot happen (the link penetrating at hi stays); be safe
        for lk in range(k):
            active[lk] = True
        _edge_links(seg0, a, k, rot, ux, uy, lo * step, seg)
        glo = _moving(seg, a, k, x, y, c, s, circ, ell, cap, verts, offs, bound, r_link, True, active)
    if math.isnan(ghi):
        _edge_links(seg0, a, k, rot, ux, uy, hi * step, seg)
        ghi = _moving(seg, a, k, x, y, c, s, circ, ell, cap, verts, offs, bound, r_link, True, active)
    side = 0
    for _ in range(60):
        if hi - lo <= tol:
            break
        t = 0.5 * (lo + hi)
        if glo > 0.0 and ghi < 0.0:
            t = (lo * ghi - hi * glo) / (ghi - glo)
            if not (lo < t < hi):
                t = 0.5 * (lo + hi)
        _edge_links(seg0, a, k, rot, ux, uy, t * step, seg)
        g = _moving(seg, a, k, x, y, c, s, circ, ell, cap, verts, offs, bound, r_link, True, active)
        if g < 0.0:
            if side == -1:  # Anderson–Björck: shrink the kept end's value
                mm = 1.0 - g / ghi
                glo *= mm if mm > 0.0 else 0.5
            hi = t
            ghi = g
            side = -1
        else:
            if side == 1:
                mm = 1.0 - g / glo
                ghi *= mm if mm > 0.0 else 0.5
            lo = t
            glo = g
            side = 1
            if g < 1e-13:
                break  # on the free side within 1e-13 m of contact
    return base + lo * step


@nrt_free
def _bisect(types, gvals, segs, stride, i, a, dirn, x, y, c, s, circ, ell, cap, verts, offs,
            bound, r_link, iters, seg, active, lip):
    """Last free value of joint a on the edge from node i toward its colliding neighbour.

    The crossing of the penetration predicate, to 2**-iters of the cell: a few bisection
    steps isolate it (:func:`_isolate`), then regula falsi with the Anderson–Björck step on
    the signed clearance converges superlinearly (:func:`_refine`); the value returned is
    always on the free side. Links that a Lipschitz bound shows cannot touch within the
    isolated bracket are left out of the regula falsi steps (they cannot move the crossing).
    """
    lo, hi, glo, ghi, ux, uy = _isolate(types, gvals, segs, stride, i, a, dirn, x, y, c, s, circ, ell, cap,
                                        verts, offs, bound, r_link, iters, seg, active, lip)
    return _refine(types, gvals, segs, stride, i, a, dirn, x, y, c, s, circ, ell, cap, verts, offs,
                   bound, r_link, iters, seg, active, lip, lo, hi, glo, ghi, ux, uy)


@kernel(inline="always")
def _edge_into(nb, j, e):
    """(i, a, dirn): the edge into node j from its neighbour ``nb[j, e]``, along axis a in
    direction dirn (``nb[j, 2a + 1]`` is j + stride, so that edge runs down)."""
    return nb[j, e], e // 2, -1 if e % 2 else 1


@kernel(inline="always")
def _lower(V, nl, bits, j, val):
    """V[g, j] ← min(V[g, j], val) for the sets g < nl whose bit is set in ``bits``."""
    for g in range(nl):
        if (bits >> g) & 1 and val < V[g, j]:
            V[g, j] = val


@nrt_free
def _sources_at(j, cmask, adm_j, V, nl, types, gvals, segs, stride, nb, nodes, w, x, y, c, s, circ, ell,
                cap, verts, offs, bound, r_link, iters, seg, wact, wlip, wf, wb):
    """Lower ``V[g, j]`` (g < nl) to the best boundary point on an edge into the penetrating
    node j from a node i of set g's component (bit g of ``cmask[i] & adm_j``).

    A boundary point b on the edge i → j along axis a is a source at j of value
    w_a·|θ_j,a − b|, and all of them propagate alike from j, so only the lowest counts.
    With several edges into j, each is first isolated (:func:`_isolate`); its bracket
    bounds its value, and an edge whose lower bound exceeds, in every set that has it,
    the upper bound of another is not refined: it cannot be the lowest. ``V`` is the same
    as with every edge refined, bit for bit (the bracket contains the refined point, and
    the values are monotone in it). ``wact``, ``wlip`` (2k, k), ``wf`` (2k, 6) and ``wb``
    (2k, 2) int64 (an edge's set bits and neighbour slot e) are workspace.
    """
    n = gvals.shape[1]
    ne = 0
    for e in range(nb.shape[1]):
        i = nb[j, e]
        if i < 0:
            continue
        bits = cmask[i] & adm_j
        if bits != 0:
            wb[ne, 0] = bits
            wb[ne, 1] = e
            ne += 1
    if ne == 1:
        i, a, dirn = _edge_into(nb, j, wb[0, 1])
        b = _bisect(types, gvals, segs, stride, i, a, dirn, x, y, c, s, circ, ell, cap, verts, offs,
                    bound, r_link, iters, seg, wact[0], wlip[0])
        _lower(V, nl, wb[0, 0], j, w[a] * abs(nodes[j, a] - b))
        return
    for q in range(ne):
        i, a, dirn = _edge_into(nb, j, wb[q, 1])
        lo, hi, glo, ghi, ux, uy = _isolate(types, gvals, segs, stride, i, a, dirn, x, y, c, s, circ, ell, cap,
                                            verts, offs, bound, r_link, iters, seg, wact[q], wlip[q])
        wf[q, 0] = lo
        wf[q, 1] = hi
        wf[q, 2] = glo
        wf[q, 3] = ghi
        wf[q, 4] = ux
        wf[q, 5] = uy
        base, step = _edge_step(gvals, stride, n, i, a, dirn)
        _lower(V, nl, wb[q, 0], j, w[a] * abs(nodes[j, a] - (base + lo * step)))
    for q in range(ne):
        i, a, dirn = _edge_into(nb, j, wb[q, 1])
        bits = wb[q, 0]
        base, step = _edge_step(gvals, stride, n, i, a, dirn)
        lb = w[a] * abs(nodes[j, a] - (base + wf[q, 1] * step))
        need = False
        for g in range(nl):
            if (bits >> g) & 1 and lb <= V[g, j] + 1e-15:
                need = True
                break
        if need:
            b = _refine(types, gvals, segs, stride, i, a, dirn, x, y, c, s, circ, ell, cap, verts, offs, bound,
                        r_link, iters, seg, wact[q], wlip[q], wf[q, 0], wf[q, 1], wf[q, 2], wf[q, 3], wf[q, 4],
                        wf[q, 5])
            _lower(V, nl, bits, j, w[a] * abs(nodes[j, a] - b))


@nrt_free
def _boundary_value(cu, cs, stamp, types, gvals, segs, stride, i, a, dirn, x, y, c, s, circ, ell,
                    cap, verts, offs, bound, r_link, iters, seg, active, lip):
    """The edge's boundary point, computed once per pose whichever admissible sets ask."""
    slot = 0 if dirn > 0 else 1
    if cs[slot, a, i] != stamp:
        cu[slot, a, i] = _bisect(types, gvals, segs, stride, i, a, dirn, x, y, c, s, circ, ell,
                                 cap, verts, offs, bound, r_link, iters, seg, active, lip)
        cs[slot, a, i] = stamp
    return cu[slot, a, i]
