"""Seconds per (design, object) pair of the serial evaluator, on whole finger groups.

For each topology given, one seeded finger group of `configs/modelw.yaml` (the design's
palm widths, as a sweep task evaluates them) is scored on each object given at the
default resolution; prints the seconds per pair of each (topology, object) and their
mean. Uses only the public API that every version since 0.2.0 has, so a paired
comparison of two checkouts is

    PYTHONPATH=old/src python benchmarks/group_time.py 3 RR,RRP,RRR,PRR,RP,PR T3,T9,T7,T1,T5
    python benchmarks/group_time.py 3 RR,RRP,RRR,PRR,RP,PR T3,T9,T7,T1,T5

(arguments: seed, topologies, objects). Compilation happens on a warm-up pair first and
is not timed.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0
    from handopt.config import load_config
    from handopt.families.serial.design import design_from_params
    from handopt.families.serial.evaluate import evaluate_serial_group
    from handopt.objects import builtin
    from handopt.sweep.sampling import sample_designs

    seed = int(argv[0]) if argv else 0
    topos = argv[1].split(",") if len(argv) > 1 else ["RR", "RRP", "RRR", "PRR", "RP"]
    objs = argv[2].split(",") if len(argv) > 2 else ["T3", "T9", "T7", "T1"]
    cfg = load_config(ROOT / "configs" / "modelw.yaml")
    res, const = cfg.resolution, cfg.constants
    groups: dict = {}
    for d in sample_designs(cfg):
        key = (d.topology, tuple(v for k, v in sorted(d.params.items()) if k != "palm"))
        groups.setdefault(key, []).append(d)
    rng = np.random.default_rng(seed)
    keys = list(groups)
    first = groups[keys[0]][0]
    evaluate_serial_group([design_from_params(first.topology, first.params)], builtin("T3"), res, const, cfg.seed,
                          [first.design_id])  # compile
    total = pairs = 0.0
    for topo in topos:
        ks = [k for k in keys if k[0] == topo]
        g = groups[ks[int(rng.integers(len(ks)))]]
        sd = [design_from_params(d.topology, d.params) for d in g]
        for o in objs:
            t = time.perf_counter()
            evaluate_serial_group(sd, builtin(o), res, const, cfg.seed, [d.design_id for d in g])
            dt = time.perf_counter() - t
            print(f"{topo:4s} {o:4s} {dt / len(g):.3f} s/pair")
            total += dt
            pairs += len(g)
    print(f"mean s/pair {total / pairs:.4f} over {pairs:.0f} pairs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
