"""Numba kernels of energy-bounded caging: escape barriers (docs/model.md §5).

The barrier B_c(q) is the lowest "max energy along a path" over 6-connected grid paths
from q to the border of the x/y box (θ wraps, infeasible poses block). It is computed by a
flood from the border: a plain FIFO flood along non-descending steps settles almost every
pose (B = E there), and a minimax Dijkstra with a small heap settles the rest (see
:func:`_flood`). B is always one of the E values, so this equals, bit for bit, the
union–find formulation of :func:`barrier_all` (adding poses in increasing energy; a
component gets B = e when it first touches the border), the tests' independent oracle.
The public wrappers are in :mod:`handopt.families.serial.caging`.
"""
from __future__ import annotations

import numpy as np

from handopt.jit import kernel, nrt_free

__all__: list[str] = []  # kernels only; the wrappers are public


@nrt_free
def _find(parent, i):
    root = i
    while parent[root] != root:
        root = parent[root]
    while parent[i] != root:
        nxt = parent[i]
        parent[i] = root
        i = nxt
    return root


@kernel
def _barrier_one(E, feas, nx, ny, nt, B, parent, escaped, head, tail, nxt, added):
    P = nx * ny * nt
    for i in range(P):
        B[i] = np.inf
        parent[i] = i
        escaped[i] = False
        head[i] = i
        tail[i] = i
        nxt[i] = -1
        added[i] = False
    order = np.argsort(E)
    for oi in range(P):
        i = order[oi]
        if not feas[i]:
            continue
        e = E[i]
        if not np.isfinite(e):
            continue
        added[i] = True
        it = i // (ny * nt)
        jt = (i // nt) % ny
        kt = i % nt
        if it == 0 or it == nx - 1 or jt == 0 or jt == ny - 1:
            escaped[i] = True
            B[i] = e
        for dn in range(6):
            a = it
            b = jt
            c = kt
            if dn == 0:
                a -= 1
            elif dn == 1:
                a += 1
            elif dn == 2:
                b -= 1
            elif dn == 3:
                b += 1
            elif dn == 4:
                if nt < 2:
                    continue
                c = (c - 1) % nt
            else:
                if nt < 3:
                    continue
                c = (c + 1) % nt
            if a < 0 or a >= nx or b < 0 or b >= ny:
                continue
            j = (a * ny + b) * nt + c
            if not added[j]:
                continue
            ri = _find(parent, i)
            rj = _find(parent, j)
            if ri == rj:
                continue
            ei = escaped[ri]
            ej = escaped[rj]
            if ei != ej:
                # the not-yet-escaped side escapes now, at level e
                r = rj if ei else ri
                m = head[r]
                while m != -1:
                    B[m] = e
                    m = nxt[m]
            # merge lists: rj into ri
            nxt[tail[ri]] = head[rj]
            tail[ri] = tail[rj]
            parent[rj] = ri
            escaped[ri] = ei or ej
        # a pose whose own component has escaped earlier keeps its assignment
        r = _find(parent, i)
        if escaped[r] and B[i] == np.inf:
            B[i] = e


@kernel
def barrier_all(E, feas, nx, ny, nt):
    C = E.shape[0]
    P = E.shape[1]
    out = np.empty((C, P))
    parent = np.empty(P, dtype=np.int64)
    escaped = np.empty(P, dtype=np.bool_)
    head = np.empty(P, dtype=np.int64)
    tail = np.empty(P, dtype=np.int64)
    nxt = np.empty(P, dtype=np.int64)
    added = np.empty(P, dtype=np.bool_)
    B = np.empty(P)
    for c in range(C):
        _barrier_one(E[c], feas, nx, ny, nt, B, parent, escaped, head, tail, nxt, added)
        out[c] = B
    return out


@kernel
def _neighbours(feas, nx, ny, nt):
    """Feasible 6-neighbours of every pose, (P·6,) int32 padded with −1 (the same graph as
    the union–find: θ wraps, one θ neighbour when nt = 2, none when nt = 1)."""
    P = nx * ny * nt
    nbr = np.full(P * 6, -1, np.int32)
    for i in range(nx):
        for j in range(ny):
            for t in range(nt):
                q = (i * ny + j) * nt + t
                if not feas[q]:
                    continue
                k = 6 * q
                for dn in range(6):
                    if dn == 0:
                        w = q - ny * nt if i > 0 else -1
                    elif dn == 1:
                        w = q + ny * nt if i < nx - 1 else -1
                    elif dn == 2:
                        w = q - nt if j > 0 else -1
                    elif dn == 3:
                        w = q + nt if j < ny - 1 else -1
                    elif dn == 4:
                        w = q - t + (t - 1) % nt if nt >= 2 else -1
                    else:
                        w = q - t + (t + 1) % nt if nt >= 3 else -1
                    if w >= 0 and feas[w]:
                        nbr[k] = w
                        k += 1
    return nbr


@kernel
def _border(feas, nx, ny, nt):
    """Flat indices of the feasible poses on the x/y border (the escape set)."""
    out = []
    for i in range(nx):
        for j in range(ny):
            if i == 0 or i == nx - 1 or j == 0 or j == ny - 1:
                for t in range(nt):
                    q = (i * ny + j) * nt + t
                    if feas[q]:
                        out.append(q)
    return np.array(out, dtype=np.int64)


@nrt_free
def _flood(e, nbr, border, B, seen, queue, hk, hv):
    """Barrier of one command: B (P,) filled in place (+inf where unreached).

    ``e`` (P,) energies (poses with a non-finite energy block paths, as infeasible ones
    do); ``nbr`` from :func:`_neighbours`; ``seen`` (P,) uint8, ``queue`` (P,) int32 and
    the heap ``hk``, ``hv`` (6P,) are work arrays. Returns n: ``queue[:n]`` are the poses
    with finite energy that phase 1 did not settle (B = E at all the others).

    Phase 1 floods uphill from the border with a plain FIFO: stepping from u to a
    neighbour w with e[w] ≥ B[u] gives B[w] = e[w] exactly (B ≥ E always, and the path via
    u attains it). That settles almost every pose (typically all but ~1 %).
    Phase 2 is a minimax Dijkstra (binary heap, lazy deletion) over the rest, seeded by
    the settled poses around it: any escape path leaves the settled set for the last
    time at some settled u, so its cost is ≥ max(B[u], max E after u).
    """
    P = e.shape[0]
    for q in range(P):
        B[q] = np.inf
        seen[q] = 0 if np.isfinite(e[q]) else 1  # non-finite energy: blocked for good
    tail = 0
    for s in border:
        if seen[s] == 0:
            seen[s] = 1
            B[s] = e[s]  # the escape set itself: B = E
            queue[tail] = s
            tail += 1
    head = 0
    while head < tail:
        u = queue[head]
        head += 1
        eu = e[u]  # = B[u] in this phase
        for k in range(6 * u, 6 * u + 6):
            w = nbr[k]
            if w < 0:
                break
            if seen[w] == 0 and e[w] >= eu:
                seen[w] = 1
                B[w] = e[w]
                queue[tail] = w
                tail += 1
    # phase 2: seed the heap with the unsettled poses next to settled ones
    n = 0
    nrest = 0
    for w in range(P):
        if seen[w]:
            continue
        queue[nrest] = w  # the queue now lists the poses left to phase 2
        nrest += 1
        t = np.inf
        for k in range(6 * w, 6 * w + 6):
            u = nbr[k]
            if u < 0:
                break
            if seen[u] and B[u] < t:  # seen here means settled (blocked poses are +inf)
                t = B[u]
        if t < np.inf:
            B[w] = max(e[w], t)  # tentative
            n = _push(hk, hv, n, B[w], w)
    while n > 0:
        t = hk[0]
        w = hv[0]
        n = _pop(hk, hv, n)
        if seen[w] or t > B[w]:
            continue  # stale entry
        seen[w] = 1
        for k in range(6 * w, 6 * w + 6):
            x = nbr[k]
            if x < 0:
                break
            if seen[x] == 0:
                tx = max(e[x], t)
                if tx < B[x]:
                    B[x] = tx
                    n = _push(hk, hv, n, tx, x)
    return nrest


@kernel(inline="always")
def _push(hk, hv, n, key, val):
    i = n
    while i > 0:
        p = (i - 1) >> 1
        if hk[p] <= key:
            break
        hk[i] = hk[p]
        hv[i] = hv[p]
        i = p
    hk[i] = key
    hv[i] = val
    return n + 1


@kernel(inline="always")
def _pop(hk, hv, n):
    n -= 1
    key = hk[n]
    val = hv[n]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= n:
            break
        if c + 1 < n and hk[c + 1] < hk[c]:
            c += 1
        if hk[c] >= key:
            break
        hk[i] = hk[c]
        hv[i] = hv[c]
        i = c
    hk[i] = key
    hv[i] = val
    return n


@kernel
def flood_work(feas, nx, ny, nt):
    """What :func:`_flood` needs for every command of one pose grid: (nbr, border, seen,
    queue, hk, hv), the grid's neighbours and escape border and the work arrays."""
    P = feas.shape[0]
    return (_neighbours(feas, nx, ny, nt), _border(feas, nx, ny, nt), np.empty(P, np.uint8),
            np.empty(P, np.int32), np.empty(6 * P + 1), np.empty(6 * P + 1, np.int32))


@kernel
def flood_all(E, feas, nx, ny, nt):
    C, P = E.shape
    nbr, border, seen, queue, hk, hv = flood_work(feas, nx, ny, nt)
    out = np.empty((C, P))
    for c in range(C):
        _flood(E[c], nbr, border, out[c], seen, queue, hk, hv)
    return out
