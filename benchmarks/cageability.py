"""Cageability without a command sample: an experiment outside the model (docs/performance.md).

The model counts a test pose as cageable when one of the design's sampled command pairs
cages the object there (docs/model.md §6), so H grows with ``commands`` and does not
converge in it. This script measures two sample-free alternatives on the convergence
sample of ``benchmarks/convergence.py`` (same seed, same 30 designs):

- *own*: the object is caged at q under the hand closed onto it at q: each finger
  commanded to its free grid node nearest (weighted L1) to its all-closed node, among the
  nodes of its free component at q;
- *closed*: caged at q under the closed pair of some test pose (the union over the
  distinct pairs of every test pose).

For each (design, object) and resolution it prints one JSON row: H with the sampled
cageability (the model's ``manipulability``), with *own* and with *closed*, the mean
radius over every test pose, the three cageable shares, the number of distinct closed
pairs and the seconds; then, for ``--against``, the change of each mean from the default.

    python benchmarks/cageability.py [--objects T3 T8] [--against finer] [-j 2] [--out FILE]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _closed_nodes(fm, shape, poses, constants, iters: int, right: bool) -> np.ndarray:
    """Per pose, the finger's free node nearest its all-closed node (-1: none free)."""
    from handopt.families.serial.energy_tables import finger_energy_table
    from handopt.families.serial.fields import finger_frame_poses
    from handopt.families.serial.packing import pack_shape

    d = fm.design
    nodes = fm.grid.node_values()
    prism = np.asarray(fm.grid.is_prismatic, bool)
    n = len(fm.grid.values[0])
    closed = int(np.where(prism, n - 1, 0) @ (n ** np.arange(len(prism) - 1, -1, -1)))
    U = np.abs(nodes - nodes[closed]) @ fm.grid.weights
    types = np.array([1 if c == "P" else 0 for c in d.topology], dtype=np.int64)
    E, _ = finger_energy_table(types, np.array(d.d), np.array(d.phi), np.ascontiguousarray(np.stack(fm.grid.values)),
                               fm.grid.weights, fm.admissible, fm.open_idx, *pack_shape(shape, mirror=right),
                               float(shape.L), constants.r_link, d.palm,
                               np.ascontiguousarray(finger_frame_poses(poses, d.palm, right)),
                               np.arange(len(nodes), dtype=np.int64), int(iters), bisect_all=True)
    cost = np.where(E == 0.0, U[None, :], np.inf)  # E = 0 exactly on the free component's nodes
    best = np.argmin(cost, axis=1)
    best[~np.isfinite(cost[np.arange(len(best)), best])] = -1
    return best


def pair_row(design, key, res, constants, seed, label) -> dict | None:
    from handopt.families.serial.design import design_from_params
    from handopt.families.serial.evaluate import field_for
    from handopt.families.serial.fields import finger_model
    from handopt.families.serial.grids import pose_grid
    from handopt.families.serial.scoring import pose_arrays
    from handopt.objects import builtin

    t0 = time.perf_counter()
    sd = design_from_params(design.topology, design.params)
    fm = finger_model(sd, constants, res.joint_samples)
    if not fm.valid:
        return None
    shape = builtin(key)
    grid = pose_grid(res, shape.symmetry_order)
    tests = np.flatnonzero(np.broadcast_to(grid.test[:, :, None], grid.shape).ravel())
    poses = grid.poses()[tests]
    cl, cr = (_closed_nodes(fm, shape, poses, constants, res.boundary_iterations, right) for right in (False, True))
    good = (cl >= 0) & (cr >= 0)
    pairs, inv = np.unique(np.stack([cl[good], cr[good]], 1), axis=0, return_inverse=True)
    sampled = field_for(sd, shape, res, constants, seed, design.design_id, grid=grid)
    r, _, cageable, _, _ = pose_arrays(sampled.field.E, sampled.field.feasible, grid, sampled.sets,
                                       constants.eps_cage)
    own = np.zeros(len(poses), bool)
    closed = np.zeros(len(poses), bool)
    if len(pairs):
        ev = field_for(sd, shape, res, constants, seed, design.design_id, grid=grid,
                       commands=pairs.astype(np.int64))
        caged = ev.caged.reshape(len(pairs), -1)[:, tests]  # (pairs, test poses)
        own[good] = caged[inv.ravel(), np.flatnonzero(good)]
        closed = caged.any(axis=0)
    return dict(design=design.design_id, topology=design.topology, object=key, res=label,
                H_sampled=float(np.where(cageable, r, 0.0).mean()), H_own=float(np.where(own, r, 0.0).mean()),
                H_closed=float(np.where(closed, r, 0.0).mean()), radius=float(r.mean()),
                cage_sampled=float(cageable.mean()), cage_own=float(own.mean()), cage_closed=float(closed.mean()),
                pairs=int(len(pairs)), seconds=time.perf_counter() - t0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--designs", type=int, default=30)
    ap.add_argument("--objects", nargs="+", default=["T3", "T8"])
    ap.add_argument("--seed", type=int, default=0, help="seed of the design sample")
    ap.add_argument("--against", default="finer", help="'finer' (docs/model.md §9) or key=value pairs as "
                                                       "benchmarks/convergence.py takes them")
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, help="also write the rows here (JSON)")
    args = ap.parse_args(argv)

    from joblib import Parallel, delayed

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from convergence import resolution_against

    from handopt.config import load_config
    from handopt.sweep.sampling import sample_designs
    from handopt.sweep.tasks import settings_from_config

    cfg = load_config(ROOT / "configs" / "modelw.yaml")
    designs = sample_designs(cfg)
    rng = np.random.default_rng(args.seed)
    pick = [designs[i] for i in sorted(rng.choice(len(designs), args.designs, replace=False))]
    st = settings_from_config(cfg)["serial"]
    base = st.resolution.model_copy(update=dict(manipulation=False))
    other = resolution_against(args.against, base)
    jobs = [(d, k, res, label) for label, res in (("default", base), ("other", other)) for d in pick
            for k in args.objects]
    rows = [r for r in Parallel(n_jobs=args.jobs)(delayed(pair_row)(d, k, res, st.constants, cfg.seed, label)
                                                  for d, k, res, label in jobs) if r is not None]
    for r in rows:
        print(json.dumps(r))
    if args.out:
        args.out.write_text(json.dumps(rows))
    by = {}
    for r in rows:
        by.setdefault(r["design"], {}).setdefault(r["res"], []).append(r)
    both = [d for d, v in by.items() if len(v.get("default", [])) == len(v.get("other", [])) == len(args.objects)]
    print(f"# {len(both)} valid designs x {len(args.objects)} objects; other: {other!r}")
    for col in ("H_sampled", "H_own", "H_closed", "radius", "cage_sampled", "cage_own", "cage_closed", "pairs",
                "seconds"):
        a, b = (np.array([np.mean([r[col] for r in by[d][side]]) for d in both]) for side in ("default", "other"))
        print(f"{col:12s} default {a.mean():10.5f}  other {b.mean():10.5f}  change {b.mean() / a.mean() - 1:+7.1%}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
