"""Numba kernels of quasi-static motion on energy maps (docs/model.md §11).

Poses are flat indices ``q = (i·ny + j)·nt + t`` of the (x, y, θ) grid, energies ``e``
(P,) of one command with +inf at infeasible poses. One step moves the object to the
lowest of its 26 neighbours (θ wraps over the symmetry period; ties by lowest flat
index) when that lowers the energy by more than ``eps_move``; the walk stops at a rest
pose (a local minimum) or escapes on reaching the x/y border. Energies fall strictly
along a walk, so a walk never revisits a pose and is at most P poses long.

A walk's *winding* is the sum of its θ index steps (−1, 0 or +1 each): the rotation
it gave the object, unwrapped, in θ steps. The public wrappers are in
:mod:`handopt.families.serial.motion` and :mod:`handopt.families.serial.manipulation`.
"""
from __future__ import annotations

import numpy as np

from handopt.families.serial.kernels.caging import _flood, flood_work
from handopt.jit import kernel

__all__: list[str] = []  # kernels only; the wrappers are public

ESCAPED = -1  # end pose of a walk that reached the border


@kernel
def _step(e, nx, ny, nt, q, eps_move):
    """One step from interior pose ``q``: ``(next pose, θ step)``, or ``(q, 0)`` at rest."""
    i = q // (ny * nt)
    j = (q // nt) % ny
    t = q % nt
    best = -1
    best_e = np.inf
    best_dt = 0
    for di in range(-1, 2):
        for dj in range(-1, 2):
            for dt in range(-1, 2):
                if di == 0 and dj == 0 and dt == 0:
                    continue
                if dt != 0 and (nt < 2 or (nt == 2 and dt == 1)):
                    continue  # one orientation, or the same neighbour twice
                w = ((i + di) * ny + (j + dj)) * nt + (t + dt) % nt
                ew = e[w]
                if ew < best_e or (ew == best_e and w < best):
                    best = w
                    best_e = ew
                    best_dt = dt
    if best >= 0 and best_e < e[q] - eps_move:
        return best, best_dt
    return q, 0


@kernel(inline="always")
def _on_border(q, nx, ny, nt):
    i = q // (ny * nt)
    j = (q // nt) % ny
    return i == 0 or i == nx - 1 or j == 0 or j == ny - 1


@kernel
def walk(e, nx, ny, nt, q0, eps_move):
    """The walk from feasible pose ``q0``: ``(poses (n,) int64, θ steps (n,) int64, end)``
    where ``end`` is the rest pose or ESCAPED; θ steps[k] led into poses[k] (steps[0] = 0)."""
    P = e.shape[0]
    poses = np.empty(P, np.int64)
    steps = np.zeros(P, np.int64)
    poses[0] = q0
    n = 1
    q = q0
    while True:
        if _on_border(q, nx, ny, nt):
            return poses[:n].copy(), steps[:n].copy(), ESCAPED
        nq, dt = _step(e, nx, ny, nt, q, eps_move)
        if nq == q:
            return poses[:n].copy(), steps[:n].copy(), q
        poses[n] = nq
        steps[n] = dt
        n += 1
        q = nq


@kernel
def rest_states(E, feas, nx, ny, nt, eps_cage, eps_move):
    """The caged rest states of every command: ``(command (S,), pose (S,))`` int64, sorted
    by command, then pose.

    A state is an interior pose where the walk under the command stops (no neighbour
    lower by more than ``eps_move``) and the object is caged, B − E ≥ ``eps_cage``
    (docs/model.md §5). With ``eps_cage`` > 0 only the poses the border flood left to its
    minimax phase can be caged (B = E at the others), so only those are tested.
    """
    _, cmd, pose = caged_and_rest_states(E, feas, nx, ny, nt, np.empty(0, np.int64), eps_cage, eps_move)
    return cmd, pose


@kernel
def walk_ends(E, nx, ny, nt, starts, eps_move):
    """Where the walk under every command ends from each start pose: ``(end (R, C),
    winding (R, C))`` int64, end = rest pose or ESCAPED.

    ``starts`` (R,) are feasible poses. Walks of one command share their tails: each pose
    a walk passes gets its end and remaining winding, so later walks stop there.
    """
    C, P = E.shape
    R = starts.shape[0]
    end = np.empty((R, C), np.int64)
    wind = np.empty((R, C), np.int64)
    memo_end = np.full(P, -2, np.int64)  # -2: not known yet
    memo_wind = np.zeros(P, np.int64)
    touched = np.empty(P, np.int64)
    path = np.empty(P, np.int64)
    dts = np.empty(P, np.int64)
    for c in range(C):
        e = E[c]
        nt_ = 0
        for r in range(R):
            q = starts[r]
            n = 0
            while memo_end[q] == -2:
                if _on_border(q, nx, ny, nt):
                    memo_end[q] = ESCAPED
                    memo_wind[q] = 0
                    touched[nt_] = q
                    nt_ += 1
                    break
                nq, dt = _step(e, nx, ny, nt, q, eps_move)
                if nq == q:
                    memo_end[q] = q
                    memo_wind[q] = 0
                    touched[nt_] = q
                    nt_ += 1
                    break
                path[n] = q
                dts[n] = dt
                n += 1
                q = nq
            fin = memo_end[q]
            w = memo_wind[q]
            for k in range(n - 1, -1, -1):
                w += dts[k]
                memo_end[path[k]] = fin
                memo_wind[path[k]] = w
                touched[nt_] = path[k]
                nt_ += 1
            end[r, c] = fin
            wind[r, c] = w
        for k in range(nt_):
            memo_end[touched[k]] = -2
    return end, wind


@kernel
def scc_windings(n_states, indptr, dst, wind, label, n_labels):
    """Unwrapped θ spans of the strongly connected sets of the manipulation graph.

    ``indptr``/``dst``/``wind`` are the graph in CSR form (edges with their winding, θ
    steps); ``label`` (n_states,) the set of each state. A breadth-first walk from each
    set's first state gives every state of the set a potential (its θ unwrapped along the
    walk's edges); an edge inside the set that disagrees with the potentials closes a
    cycle with non-zero winding (the object turns a whole symmetry period around it).

    Returns ``(span (n_labels,) int64, winds (n_labels,) bool)``: the largest potential
    difference in the set, and whether the set has such a cycle.
    """
    phi = np.zeros(n_states, np.int64)
    done = np.zeros(n_states, np.bool_)
    span = np.zeros(n_labels, np.int64)
    winds = np.zeros(n_labels, np.bool_)
    queue = np.empty(n_states, np.int64)
    for s0 in range(n_states):
        if done[s0]:
            continue
        lab = label[s0]
        done[s0] = True
        phi[s0] = 0
        lo = 0
        hi = 0
        head = 0
        tail = 1
        queue[0] = s0
        while head < tail:
            u = queue[head]
            head += 1
            for k in range(indptr[u], indptr[u + 1]):
                v = dst[k]
                if label[v] != lab:
                    continue
                p = phi[u] + wind[k]
                if not done[v]:
                    done[v] = True
                    phi[v] = p
                    lo = min(lo, p)
                    hi = max(hi, p)
                    queue[tail] = v
                    tail += 1
                elif phi[v] != p:
                    winds[lab] = True
        span[lab] = hi - lo
    return span, winds


@kernel
def caged_and_rest_states(E, feas, nx, ny, nt, tidx, eps_cage, eps_move):
    """:func:`handopt.families.serial.kernels.scoring.caged_at` and :func:`rest_states`
    from one flood per command: ``(caged (C, T) bool at the poses tidx, command (S,),
    pose (S,))``, each equal to what the two kernels return apart."""
    C, P = E.shape
    nbr, border, seen, queue, hk, hv = flood_work(feas, nx, ny, nt)
    B = np.empty(P)
    slot = np.full(P, -1, np.int64)
    for k in range(tidx.shape[0]):
        slot[tidx[k]] = k
    caged = np.zeros((C, tidx.shape[0]), np.bool_)
    cmd = []
    pose = []
    cand = np.empty(P, np.int64)
    for c in range(C):
        e = E[c]
        nrest = _flood(e, nbr, border, B, seen, queue, hk, hv)
        m = 0
        if eps_cage > 0.0:  # B = E at the poses the flood's first phase settled
            for k in range(nrest):
                cand[m] = queue[k]
                m += 1
        else:
            for q in range(P):
                cand[m] = q
                m += 1
        got = np.sort(cand[:m])
        for k in range(m):
            q = got[k]
            ok = feas[q] and B[q] - e[q] >= eps_cage
            if slot[q] >= 0:
                caged[c, slot[q]] = ok
            if not ok or not np.isfinite(e[q]) or _on_border(q, nx, ny, nt):
                continue
            nq, _ = _step(e, nx, ny, nt, q, eps_move)
            if nq == q:
                cmd.append(c)
                pose.append(q)
    out_c = np.empty(len(cmd), np.int64)
    out_p = np.empty(len(cmd), np.int64)
    for k in range(len(cmd)):
        out_c[k] = cmd[k]
        out_p[k] = pose[k]
    return caged, out_c, out_p
