"""The boundary-point search against plain bisection on the penetration predicate, and the
per-node sources against refining every edge.

The kernel decides some bisection steps from earlier steps' clearance bounds (Lipschitz
implication) instead of evaluating them; the bracket it reaches must be exactly the one
plain bisection reaches, evaluating every step. It also leaves unrefined the edges into a
node whose brackets show they cannot give that node's lowest source; the sources must be
exactly those of refining every edge.
"""
import math

import numpy as np
import pytest

from handopt.families.serial.kernels.boundary import (
    ISOLATION_STEPS,
    R_JOINT,
    _bisect,
    _edge_links,
    _edge_step,
    _isolate,
    _moving,
    _sources_at,
)
from handopt.families.serial.kernels.collide import _collide, _prepare
from handopt.families.serial.kernels.gridgraph import _component_edges, _neighbours
from handopt.families.serial.packing import pack_shape
from handopt.objects import builtin

R_LINK = 0.005


def _finger(topology, rng, n):
    types = np.array([1 if t == "P" else 0 for t in topology], dtype=np.int64)
    d = rng.uniform(0.02, 0.06, len(topology))
    phi = np.r_[rng.uniform(-0.8, 0.8), rng.uniform(-1.5, 1.5, len(topology) - 1)]
    gvals = np.stack([np.linspace(0.0, 0.04, n) if t else np.linspace(-math.pi / 2, math.pi / 2, n) for t in types])
    return types, d, phi, np.ascontiguousarray(gvals)


def _edge(types, gvals, segs, stride, i, a, dirn):
    """(base value, signed step, moves): ``moves(u, seg)`` fills ``seg`` with the links
    when joint a has moved by u from node i along the edge."""
    k = len(types)
    seg0 = segs[i]
    base, step = _edge_step(gvals, stride, gvals.shape[1], i, a, dirn)
    rot = types[a] == R_JOINT
    ux = uy = 0.0
    if not rot:
        ln = math.hypot(seg0[a, 2] - seg0[a, 0], seg0[a, 3] - seg0[a, 1])
        ux, uy = (seg0[a, 2] - seg0[a, 0]) / ln, (seg0[a, 3] - seg0[a, 1]) / ln
    return base, step, lambda u, seg: _edge_links(seg0, a, k, rot, ux, uy, u, seg)


def _plain_bisection(types, gvals, segs, stride, i, a, dirn, x, y, c, s, packed, bound, steps):
    k = len(types)
    base, step, moves = _edge(types, gvals, segs, stride, i, a, dirn)
    seg = np.empty((k, 4))
    active = np.ones(k, dtype=np.bool_)
    lo, hi = 0.0, 1.0
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        moves(mid * step, seg)
        if _moving(seg, a, k, x, y, c, s, *packed, bound, R_LINK, False, active) < 0.0:
            hi = mid
        else:
            lo = mid
    return base + lo * step


def _clearance(types, gvals, segs, stride, i, a, dirn, x, y, c, s, packed, bound, value):
    """Exact signed clearance (m) of the links ≥ a with joint a at ``value`` on the edge."""
    k = len(types)
    base, _, moves = _edge(types, gvals, segs, stride, i, a, dirn)
    seg = np.empty((k, 4))
    moves(value - base, seg)
    return _moving(seg, a, k, x, y, c, s, *packed, bound, R_LINK, True, np.ones(k, dtype=np.bool_))


def _near_poses(rng, tries, types, d, phi, gvals, packed, L, N, stride, segs, reach, total_reach, col):
    """Random object poses (x, y, cos θ, sin θ) within the finger's reach, out of ``tries``;
    ``col`` holds each yielded pose's penetrating nodes."""
    k = len(types)
    live = np.ones((k, N), dtype=np.bool_)
    status = np.zeros((k, N), dtype=np.int8)
    for _ in range(tries):
        x, y = rng.uniform(-0.08, 0.08), rng.uniform(0.0, 0.12)
        th = rng.uniform(0, 2 * math.pi)
        c, s = math.cos(th), math.sin(th)
        if not _collide(types, d, phi, gvals, *packed, L, R_LINK, x, y, c, s, N, stride, segs, reach,
                        total_reach, live, status, col):
            yield x, y, c, s


@pytest.mark.parametrize("topology,obj", [("RRR", "T9"), ("PRP", "T3"), ("RPR", "T7"), ("RRP", "T8"), ("RR", "T1")])
def test_bisection_steps_are_those_of_plain_bisection(topology, obj):
    rng = np.random.default_rng(len(topology) * 10 + int(obj[1:]))
    n = 6
    types, d, phi, gvals = _finger(topology, rng, n)
    k = len(types)
    shape = builtin(obj)
    packed = pack_shape(shape)
    L = float(shape.L)
    bound = L + R_LINK
    N, stride, nodes, segs, reach, total_reach = _prepare(types, d, phi, gvals)
    nb = _neighbours(n, k, N, stride)
    col = np.zeros(N, dtype=np.bool_)
    free, comp = np.zeros(N, dtype=np.bool_), np.zeros(N, dtype=np.bool_)
    queue = np.empty(N, dtype=np.int64)
    edges = np.empty((2 * k * N, 3), dtype=np.int64)
    seg, active, lip = np.empty((k, 4)), np.empty(k, dtype=np.bool_), np.empty(k)
    adm = np.ones(N, dtype=np.bool_)
    checked = early = 0
    for x, y, c, s in _near_poses(rng, 300, types, d, phi, gvals, packed, L, N, stride, segs, reach, total_reach,
                                  col):
        start = int(np.flatnonzero(~col)[0]) if (~col).any() else -1
        if start < 0:
            continue
        ok, m = _component_edges(adm, start, col, nb, N, free, comp, queue, edges, True)
        for e in range(m):
            i, a, dirn = (int(v) for v in edges[e])
            for steps in (3, ISOLATION_STEPS):  # so few steps: the kernel's answer is the bracket's free end
                got = _bisect(types, gvals, segs, stride, i, a, dirn, x, y, c, s, *packed, bound, R_LINK,
                              steps, seg, active, lip)
                want = _plain_bisection(types, gvals, segs, stride, i, a, dirn, x, y, c, s, packed, bound, steps)
                assert got == want, (topology, obj, x, y, c, s, i, a, dirn, steps)
            # 30 steps (the default) go on by regula falsi inside the 5-step bracket: the
            # point must stay in it, on the free side, and be the crossing plain bisection
            # finds to 2**-30 of the cell, or within 1e-13 m of contact (its early stop)
            base, step = _edge_step(gvals, stride, n, i, a, dirn)
            got = _bisect(types, gvals, segs, stride, i, a, dirn, x, y, c, s, *packed, bound, R_LINK,
                          30, seg, active, lip)
            t = (got - base) / step
            t5 = (want - base) / step
            assert t5 - 1e-12 <= t <= t5 + 2.0 ** -5 + 1e-12, (topology, obj, x, y, c, s, i, a, dirn)
            g = _clearance(types, gvals, segs, stride, i, a, dirn, x, y, c, s, packed, bound, got)
            assert g >= -1e-15  # free, up to recomputing the links from the rounded value
            want30 = _plain_bisection(types, gvals, segs, stride, i, a, dirn, x, y, c, s, packed, bound, 30)
            if abs(got - want30) > 2.0 ** -29 * abs(step):
                assert g < 1e-13, (topology, obj, x, y, c, s, i, a, dirn, got, want30, g)
                early += 1
            checked += 1
    assert checked > 200
    assert early < checked // 10  # the early stop is the exception, not the rule


@pytest.mark.parametrize("topology,obj", [("RRR", "T9"), ("RPR", "T4"), ("PRR", "T7"), ("RR", "T1")])
def test_node_sources_equal_refining_every_edge(topology, obj):
    """Two admissible sets (bits of one mask, as in the sweep's lanes): every penetrating
    node's lowest boundary source per set, against the minimum over all its edges each
    refined by :func:`_bisect`, exactly; and some edges must be dominated, so the skip is
    exercised."""
    rng = np.random.default_rng(7 * len(topology) + int(obj[1:]))
    n = 7
    types, d, phi, gvals = _finger(topology, rng, n)
    k = len(types)
    w = np.array([2.0 if t else 0.1 for t in types])
    shape = builtin(obj)
    packed = pack_shape(shape)
    L = float(shape.L)
    bound = L + R_LINK
    iters = 30
    N, stride, nodes, segs, reach, total_reach = _prepare(types, d, phi, gvals)
    nb = _neighbours(n, k, N, stride)
    col = np.zeros(N, dtype=np.bool_)
    free = np.zeros(N, dtype=np.bool_)
    queue = np.empty(N, dtype=np.int64)
    edges = np.empty((2 * k * N, 3), dtype=np.int64)
    seg, active, lip = np.empty((k, 4)), np.empty(k, dtype=np.bool_), np.empty(k)
    wact, wlip = np.empty((2 * k, k), dtype=np.bool_), np.empty((2 * k, k))
    wf, wb = np.empty((2 * k, 6)), np.empty((2 * k, 2), dtype=np.int64)
    adms = np.ones((2, N), dtype=np.bool_)
    adms[1] = rng.random(N) < 0.85
    admbits = adms[0].astype(np.int64) | (adms[1].astype(np.int64) << 1)
    nodes_checked = dominated = 0
    for x, y, c, s in _near_poses(rng, 200, types, d, phi, gvals, packed, L, N, stride, segs, reach, total_reach,
                                  col):
        starts = np.flatnonzero(~col & adms[1])
        if len(starts) == 0:
            continue
        comps = np.zeros((2, N), dtype=np.bool_)
        want = np.full((2, N), np.inf)
        for g in range(2):
            comp = np.zeros(N, dtype=np.bool_)
            ok, m = _component_edges(adms[g], int(starts[0]), col, nb, N, free, comp, queue, edges, True)
            comps[g] = comp
            for e in range(m):
                i, a, dirn = (int(v) for v in edges[e])
                j = i + dirn * stride[a]
                b = _bisect(types, gvals, segs, stride, i, a, dirn, x, y, c, s, *packed, bound, R_LINK, iters,
                            seg, active, lip)
                want[g, j] = min(want[g, j], w[a] * abs(nodes[j, a] - b))
        cmask = comps[0].astype(np.int64) | (comps[1].astype(np.int64) << 1)
        V = np.where(comps, 0.0, np.inf)
        for j in np.flatnonzero(col & (admbits != 0)):
            _sources_at(int(j), cmask, admbits[j], V, 2, types, gvals, segs, stride, nb, nodes, w, x, y, c, s,
                        *packed, bound, R_LINK, iters, seg, wact, wlip, wf, wb)
            brackets = []
            for e in range(2 * k):
                i = nb[j, e]
                if i >= 0 and cmask[i] & admbits[j]:
                    a, dirn = e // 2, (-1 if e % 2 else 1)
                    lo, hi = _isolate(types, gvals, segs, stride, i, a, dirn, x, y, c, s, *packed, bound, R_LINK,
                                      iters, seg, active, lip)[:2]
                    base, step = _edge_step(gvals, stride, n, i, a, dirn)
                    brackets.append((w[a] * abs(nodes[j, a] - (base + hi * step)),
                                     w[a] * abs(nodes[j, a] - (base + lo * step))))
            if len(brackets) > 1:
                best_ub = min(ub for _, ub in brackets)
                dominated += sum(lb > best_ub for lb, _ in brackets)
            nodes_checked += 1
        np.testing.assert_array_equal(V, np.where(comps, 0.0, want))
    assert nodes_checked > 300
    assert dominated > 20
