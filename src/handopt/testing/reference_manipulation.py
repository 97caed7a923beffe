"""Reference manipulation graph: plain loops over (x, y, θ) index triples (docs/model.md §11).

Independent of :mod:`handopt.families.serial.kernels.motion` and of the border flood:
escape barriers by a minimax Dijkstra over index triples, walks by enumerating the 26
neighbours as triples, the graph as a dict of (command, pose) states, strongly
connected sets by Kosaraju's two depth-first passes, and the θ spans by unwrapping
along a breadth-first tree. Slow; for small grids in tests.
"""
from __future__ import annotations

import heapq
import math

import numpy as np

__all__ = ["reference_walk", "reference_barrier", "reference_graph", "reference_scores"]


def _neighbours26(idx, shape):
    nx, ny, nt = shape
    i, j, t = idx
    seen = set()
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            for dt in ((-1, 0, 1) if nt >= 2 else (0,)):
                if di == dj == dt == 0:
                    continue
                w = (i + di, j + dj, (t + dt) % nt)
                if w in seen or w == idx:
                    continue
                seen.add(w)
                yield w, dt


def _flat(idx, shape) -> int:
    return int(np.ravel_multi_index(idx, shape))


def reference_walk(E_c: np.ndarray, start, eps_move: float):
    """``(poses as index triples, winding, escaped)`` of the walk from index triple
    ``start`` under the energy map ``E_c`` (nx, ny, nt), +inf infeasible."""
    shape = E_c.shape
    cur = tuple(start)
    path, wind = [cur], 0
    while True:
        i, j, _ = cur
        if i in (0, shape[0] - 1) or j in (0, shape[1] - 1):
            return path, wind, True
        best = None
        for w, dt in _neighbours26(cur, shape):
            key = (E_c[w], _flat(w, shape))
            if best is None or key < best[0]:
                best = (key, w, dt)
        if best is None or not best[0][0] < E_c[cur] - eps_move:
            return path, wind, False
        cur = best[1]
        wind += best[2]
        path.append(cur)


def reference_barrier(E_c: np.ndarray) -> np.ndarray:
    """Escape barriers of one map (nx, ny, nt) by a minimax Dijkstra from the border over
    6-connected index triples (θ wraps; non-finite energies block)."""
    nx, ny, nt = E_c.shape
    B = np.full(E_c.shape, np.inf)
    heap = []
    for idx in np.ndindex(E_c.shape):
        i, j, _ = idx
        if (i in (0, nx - 1) or j in (0, ny - 1)) and np.isfinite(E_c[idx]):
            B[idx] = E_c[idx]
            heapq.heappush(heap, (E_c[idx], idx))
    done = set()
    while heap:
        b, idx = heapq.heappop(heap)
        if idx in done:
            continue
        done.add(idx)
        i, j, t = idx
        steps = [(i - 1, j, t), (i + 1, j, t), (i, j - 1, t), (i, j + 1, t)]
        if nt >= 2:
            steps.append((i, j, (t - 1) % nt))
        if nt >= 3:
            steps.append((i, j, (t + 1) % nt))
        for w in steps:
            if not (0 <= w[0] < nx and 0 <= w[1] < ny) or not np.isfinite(E_c[w]):
                continue
            nb = max(b, E_c[w])
            if nb < B[w]:
                B[w] = nb
                heapq.heappush(heap, (nb, w))
    return B


def reference_graph(E: np.ndarray, eps_cage: float, eps_move: float, power=None) -> dict:
    """The manipulation graph of maps E (C, nx, ny, nt).

    Returns a dict: ``states`` (sorted list of (command, flat pose)), ``edges`` (dict
    state → list of (state, winding)), ``component`` (dict state → set id), ``span`` and
    ``winds`` (per set id), ``power`` (dict state → bool, from ``power(flat pose)``).
    """
    C = E.shape[0]
    shape = E.shape[1:]
    states = []
    for c in range(C):
        B = reference_barrier(E[c])
        for idx in np.ndindex(shape):
            e = E[c][idx]
            if not np.isfinite(e) or not B[idx] - e >= eps_cage:
                continue
            path, _, escaped = reference_walk(E[c], idx, eps_move)
            if not escaped and len(path) == 1:
                states.append((c, _flat(idx, shape)))
    state_set = set(states)
    edges = {}
    for (c, q) in states:
        out = []
        start = np.unravel_index(q, shape)
        for c2 in range(C):
            if c2 == c:
                continue
            path, wind, escaped = reference_walk(E[c2], start, eps_move)
            s2 = (c2, _flat(path[-1], shape))
            if not escaped and s2 in state_set:
                out.append((s2, wind))
        edges[(c, q)] = out
    comp = _kosaraju(states, edges)
    span, winds = {}, {}
    for k in set(comp.values()):
        members = [s for s in states if comp[s] == k]
        phi = {members[0]: 0}
        queue = [members[0]]
        bad = False
        while queue:
            u = queue.pop(0)
            for v, w in edges[u]:
                if comp[v] != k:
                    continue
                if v not in phi:
                    phi[v] = phi[u] + w
                    queue.append(v)
                elif phi[v] != phi[u] + w:
                    bad = True
        # states at one pose are one physical pose: their potentials must agree too
        by_pose = {}
        for s in members:
            by_pose.setdefault(s[1], set()).add(phi[s])
        bad = bad or any(len(v) > 1 for v in by_pose.values())
        span[k] = max(phi.values()) - min(phi.values())
        winds[k] = bad
    pw = {s: bool(power(s[1])) if power is not None else False for s in states}
    return {"states": states, "edges": edges, "component": comp, "span": span, "winds": winds, "power": pw,
            "shape": shape}


def _kosaraju(states, edges) -> dict:
    order, seen = [], set()
    for s in states:  # first pass: finish order (iterative depth first)
        if s in seen:
            continue
        seen.add(s)
        stack = [(s, iter(edges[s]))]
        while stack:
            u, it = stack[-1]
            for v, _ in it:
                if v not in seen:
                    seen.add(v)
                    stack.append((v, iter(edges[v])))
                    break
            else:
                order.append(u)
                stack.pop()
    rev = {s: [] for s in states}
    for u in states:
        for v, _ in edges[u]:
            rev[v].append(u)
    comp, k = {}, 0
    for s in reversed(order):
        if s in comp:
            continue
        stack = [s]
        comp[s] = k
        while stack:
            u = stack.pop()
            for v in rev[u]:
                if v not in comp:
                    comp[v] = k
                    stack.append(v)
        k += 1
    return comp


def reference_scores(graph: dict, period: float, theta_step: float) -> dict:
    """The four manipulation metrics of a :func:`reference_graph`."""
    states = graph["states"]
    turns = bool(period) and graph["shape"][2] >= 2
    cont = turns and any(graph["winds"].values())
    if not turns or not states:
        rng = 0.0
    elif cont:
        rng = 2 * math.pi
    else:
        rng = min(2 * math.pi, max(graph["span"].values()) * theta_step)
    kinds = {}
    for s in states:
        kinds.setdefault(graph["component"][s], set()).add(graph["power"][s])
    return {"rest_states": float(len(states)), "reorientation_range": rng, "continuous_rotation": float(cont),
            "power_pinch": float(any(len(v) == 2 for v in kinds.values()))}
