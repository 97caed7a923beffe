"""Metrics of a fixed sample, as JSON — to show that speed work leaves results unchanged.

    python benchmarks/sample_results.py out.json            # evaluate and write
    python benchmarks/sample_results.py --compare a.json b.json

Run it from two checkouts (e.g. ``PYTHONPATH=<old>/src``) and compare: every metric of
every pair must agree to 1e-9. The sample: 12 seeded Model W designs (all joint counts)
on T1, T3, T7, T9, and 5 finger geometries on 5 palms each (the sweep's shared-table
path) on T3, T9, at a medium resolution (boundary points to 2^-40 of a cell, so that the
old pure-bisection kernel is as exact as the new one), one design at a time.
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

METRICS = ("manipulability", "manipulability_free", "manipulability_caged", "cageable_fraction",
           "feasible_fraction", "max_radius")


def evaluate(out_path: str) -> None:
    from handopt.config import Box, Constants, Resolution
    from handopt.families.serial.design import SerialDesign
    from handopt.families.serial.evaluate import evaluate_serial
    from handopt.objects import builtin

    rng = np.random.default_rng(2026)
    res = Resolution(joint_samples=8, pose_step=0.015, angle_step=math.radians(30), commands=64,
                     pose_box=Box(x=(-0.12, 0.12), y=(-0.015, 0.21)),
                     test_box=Box(x=(-0.075, 0.075), y=(0.0, 0.15)), boundary_iterations=40)
    topos = ["RR", "RP", "PR", "RRR", "RRP", "RPR", "PRR", "PRP", "RPP", "PPR", "RRR", "RRP"]
    out = {}
    for i, topo in enumerate(topos):
        k = len(topo)
        d = SerialDesign(topo, float(rng.choice([0.04, 0.08, 0.12])), tuple(rng.uniform(0.02, 0.06, k)),
                         tuple(np.r_[rng.uniform(-0.78, 0.78), rng.uniform(-1.57, 1.57, k - 1)]))
        for obj in ("T1", "T3", "T7", "T9"):
            m = evaluate_serial(d, builtin(obj), res, Constants(), seed=7, design_id=f"s{i}")
            out[f"{i}:{topo}:{obj}"] = {k_: m[k_] for k_ in METRICS}
    # the sweep's path: one finger geometry on five palms, tables shared across palms
    from handopt.families.serial.evaluate import evaluate_serial_group

    for i, topo in enumerate(["RRR", "RRP", "PRR", "RPR", "RR"]):
        k = len(topo)
        dd = tuple(rng.uniform(0.02, 0.06, k))
        ph = tuple(np.r_[rng.uniform(-0.78, 0.78), rng.uniform(-1.57, 1.57, k - 1)])
        designs = [SerialDesign(topo, p, dd, ph) for p in (0.04, 0.06, 0.08, 0.10, 0.12)]
        for obj in ("T3", "T9"):
            ms = evaluate_serial_group(designs, builtin(obj), res, Constants(), 7, [f"g{i}p{j}" for j in range(5)])
            for j, m in enumerate(ms):
                out[f"g{i}:{topo}:p{j}:{obj}"] = {k_: m[k_] for k_ in METRICS}
    Path(out_path).write_text(json.dumps(out, indent=1, sort_keys=True))


def compare(a: str, b: str) -> None:
    A, B = json.loads(Path(a).read_text()), json.loads(Path(b).read_text())
    assert A.keys() == B.keys(), "different samples"
    worst = max(abs(A[p][m] - B[p][m]) for p in A for m in METRICS)
    nonzero = sum(1 for p in A if A[p]["manipulability_free"] > 0)
    print(f"{len(A)} pairs ({nonzero} with non-zero scores), max |difference| over all metrics: {worst:.3e}")
    sys.exit(0 if worst <= 1e-9 else 1)


if __name__ == "__main__":
    if sys.argv[1] == "--compare":
        compare(sys.argv[2], sys.argv[3])
    else:
        evaluate(sys.argv[1])
