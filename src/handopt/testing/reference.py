"""Reference evaluator: the same discrete model with plain loops and independent geometry.

Used only by tests and benchmarks to check the fast kernels (docs/model.md §9). Geometry
comes from shapely (polygons, circles, capsules: exact segment distances) and a separate
numerical method for ellipses (a dense parameter scan, Brent, then Newton on the squared
distance); graph searches are plain Python (BFS, Dijkstra with a heap); the energy minimum
is a brute-force loop over free nodes and boundary points. The per-finger gradients of
serial revision 2 and the Minkowski wrench-set radius are in
:mod:`handopt.testing.reference_gradients`. Requires shapely (the ``test`` extra).
"""
from __future__ import annotations

import heapq

import numpy as np

from handopt.config import Constants, Resolution
from handopt.families.serial.design import SerialDesign
from handopt.families.serial.grids import command_seed, pose_grid, sample_commands
from handopt.testing.reference_gradients import pose_wrench_sets
from handopt.testing.reference_model import (  # noqa: F401 (the model's public face, for tests)
    TIE_ENERGY,
    ReferenceGeometry,
    Source,
    _Finger,
    _fk,
    _mirror_shape,
    finger_pose,
    to_object,
)

__all__ = ["TIE_ENERGY", "ReferenceGeometry", "Source", "reference_evaluate"]


def _barrier(E, feas):
    """Minimax escape barrier B (docs/model.md §5): Dijkstra from the x/y border, cost =
    the largest energy along the path; θ wraps; infeasible poses block."""
    C, nx, ny, nt = E.shape
    B = np.full(E.shape, np.inf)
    for c in range(C):
        heap = [(E[c, i, j, t], (i, j, t)) for i in range(nx) for j in range(ny) for t in range(nt)
                if feas[i, j, t] and (i in (0, nx - 1) or j in (0, ny - 1))]
        heapq.heapify(heap)
        done = set()
        while heap:
            b, q = heapq.heappop(heap)
            if q in done:
                continue
            done.add(q)
            B[(c,) + q] = b
            i, j, t = q
            nb = [(i - 1, j, t), (i + 1, j, t), (i, j - 1, t), (i, j + 1, t)]
            if nt >= 2:
                nb.append((i, j, (t - 1) % nt))
            if nt >= 3:
                nb.append((i, j, (t + 1) % nt))
            for r in nb:
                if 0 <= r[0] < nx and 0 <= r[1] < ny and feas[r] and r not in done:
                    heapq.heappush(heap, (max(b, E[(c,) + r]), r))
    return B


def reference_evaluate(design: SerialDesign, shape, res: Resolution, constants: Constants,
                       seed: int = 0, design_id: str = "") -> dict:
    """Revision-2 metrics plus the arrays behind them, computed the slow way.

    Returns
    -------
    dict
        ``{"valid": False}`` for a design with no admissible configuration, else the
        metrics of docs/model.md §6 and: ``E`` (C, nx, ny, nt) hand energies of the
        sampled commands (+inf where infeasible), ``feasible`` (nx, ny, nt), ``B``, ``caged``
        (C, nx, ny, nt), ``commands`` (C, 2) node pairs, ``test_poses`` (P, 3) (C order
        over test (x, y), then θ), ``test_feasible`` (P,) and the per-test-pose arrays of
        :func:`~handopt.testing.reference_gradients.pose_wrench_sets` (per-node gradients of
        both fingers, ``W_test`` (C, P, D), ``radius``, ``radius_caged``, ``cageable``).
    """
    # the gradient module builds on this one's geometry and finger: import it here

    fing = _Finger(design, constants, res.joint_samples)
    grid = pose_grid(res, shape.symmetry_order)
    nx, ny, nt = grid.shape
    if fing.open is None:
        return {"valid": False}
    prism = [k == "P" for k in design.topology]
    cmds = sample_commands(prism, res.joint_samples, res.commands, res.symmetric_fraction,
                           command_seed(seed, design_id))
    C = len(cmds)
    geoms = (ReferenceGeometry(shape), ReferenceGeometry(_mirror_shape(shape)))
    E = np.full((C, nx, ny, nt), np.inf)
    feas = np.zeros((nx, ny, nt), bool)
    it = res.boundary_iterations
    for i, x in enumerate(grid.xs):
        for j, y in enumerate(grid.ys):
            for t, th in enumerate(grid.thetas):
                el, fl = fing.energies(geoms[0], finger_pose(design, (x, y, th), False), cmds[:, 0], it)
                er, fr = fing.energies(geoms[1], finger_pose(design, (x, y, th), True), cmds[:, 1], it)
                if fl and fr:
                    feas[i, j, t] = True
                    E[:, i, j, t] = np.array(el) + np.array(er)
    B = _barrier(E, feas)
    caged = np.array([bool(feas[q[1:]]) and B[q] - E[q] >= constants.eps_cage for q in np.ndindex(E.shape)],
                     bool).reshape(E.shape)
    idx3 = [(i, j, t) for i in range(nx) for j in range(ny) if grid.test[i, j] for t in range(nt)]
    P = len(idx3)
    poses = np.array([(grid.xs[i], grid.ys[j], grid.thetas[t]) for i, j, t in idx3]).reshape(P, 3)
    feas_flags = np.array([bool(feas[q]) for q in idx3], bool)
    held = np.array([caged[(slice(None),) + q] for q in idx3], bool).reshape(P, C).T
    out = pose_wrench_sets(fing, geoms, shape, poses, feas_flags, held, cmds, res.boundary_iterations)
    radii, held_r = out["radius"], np.where(out["cageable"], out["radius"], 0.0)

    def mean(v):
        return float(v.mean()) if P else 0.0  # no test pose: every score 0

    return {
        "valid": True,
        "E": E, "feasible": feas, "B": B, "caged": caged, "commands": cmds,
        "test_poses": poses, "test_feasible": feas_flags, **out,
        "manipulability": mean(held_r),
        "manipulability_free": mean(radii),
        "manipulability_caged": mean(out["radius_caged"]),
        "cageable_fraction": mean(out["cageable"]),
        "feasible_fraction": mean(feas_flags),
        "max_radius": float(held_r.max(initial=0.0)),
    }
