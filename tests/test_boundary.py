"""The boundary-point search against plain bisection on the penetration predicate.

The kernel decides some bisection steps from earlier steps' clearance bounds (Lipschitz
implication) instead of evaluating them; the bracket it reaches must be exactly the one
plain bisection reaches, evaluating every step.
"""
import math

import numpy as np
import pytest

from handopt.model.boundary import R_JOINT, _bisect, _edge_links, _moving
from handopt.model.freeset import _collide, _prepare
from handopt.model.geometry import pack_shape
from handopt.model.gridgraph import _component_edges, _neighbours
from handopt.objects import builtin

R_LINK = 0.005


def _finger(topology, rng, n):
    types = np.array([1 if t == "P" else 0 for t in topology], dtype=np.int64)
    d = rng.uniform(0.02, 0.06, len(topology))
    phi = np.r_[rng.uniform(-0.8, 0.8), rng.uniform(-1.5, 1.5, len(topology) - 1)]
    gvals = np.stack([np.linspace(0.0, 0.04, n) if t else np.linspace(-math.pi / 2, math.pi / 2, n) for t in types])
    return types, d, phi, np.ascontiguousarray(gvals)


def _plain_bisection(types, gvals, segs, stride, i, a, dirn, x, y, c, s, packed, bound, steps):
    k = len(types)
    n = gvals.shape[1]
    seg0 = segs[i]
    ia = (i // stride[a]) % n
    step = gvals[a, ia + dirn] - gvals[a, ia]
    rot = types[a] == R_JOINT
    ux = uy = 0.0
    if not rot:
        ln = math.hypot(seg0[a, 2] - seg0[a, 0], seg0[a, 3] - seg0[a, 1])
        ux, uy = (seg0[a, 2] - seg0[a, 0]) / ln, (seg0[a, 3] - seg0[a, 1]) / ln
    seg = np.empty((k, 4))
    active = np.ones(k, dtype=np.bool_)
    lo, hi = 0.0, 1.0
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        _edge_links(seg0, a, k, rot, ux, uy, mid * step, seg)
        if _moving(seg, a, k, x, y, c, s, *packed, bound, R_LINK, False, active) < 0.0:
            hi = mid
        else:
            lo = mid
    return gvals[a, ia] + lo * step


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
    live = np.ones((k, N), dtype=np.bool_)
    status = np.zeros((k, N), dtype=np.int8)
    col = np.zeros(N, dtype=np.bool_)
    free, comp = np.zeros(N, dtype=np.bool_), np.zeros(N, dtype=np.bool_)
    queue = np.empty(N, dtype=np.int64)
    edges = np.empty((2 * k * N, 3), dtype=np.int64)
    seg, active, lip = np.empty((k, 4)), np.empty(k, dtype=np.bool_), np.empty(k)
    adm = np.ones(N, dtype=np.bool_)
    checked = 0
    for _ in range(300):
        x, y = rng.uniform(-0.08, 0.08), rng.uniform(0.0, 0.12)
        th = rng.uniform(0, 2 * math.pi)
        c, s = math.cos(th), math.sin(th)
        if _collide(types, d, phi, gvals, *packed, L, R_LINK, x, y, c, s, N, stride, segs, reach, total_reach,
                    live, status, col):
            continue
        start = int(np.flatnonzero(~col)[0]) if (~col).any() else -1
        if start < 0:
            continue
        ok, m = _component_edges(adm, start, col, nb, N, free, comp, queue, edges, True)
        for e in range(m):
            i, a, dirn = (int(v) for v in edges[e])
            for steps in (3, 5):  # 5 or fewer steps: the kernel's answer is the bisection bracket's free end
                got = _bisect(types, gvals, segs, stride, i, a, dirn, x, y, c, s, *packed, bound, R_LINK,
                              steps, seg, active, lip)
                want = _plain_bisection(types, gvals, segs, stride, i, a, dirn, x, y, c, s, packed, bound, steps)
                assert got == want, (topology, obj, x, y, th, i, a, dirn, steps)
            checked += 1
    assert checked > 200
