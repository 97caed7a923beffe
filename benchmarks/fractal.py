"""Speed and solver outcomes of the Fractal Hand family (docs/model.md §7), by tree depth.

For each depth, solves the default design's grasp at every default test pose of the ten
built-in objects (three offsets × one symmetry period in 15° steps) and prints:

- seconds per (design, object) pair, mean and the slowest object;
- the share of test poses whose solve converged, moved away (the object travelled
  SETTLE_BOUND·L from the test pose, where the solve stops: not settled there, by design;
  it may still come to rest further on), failed otherwise while touching (the solver gave
  up: a number to keep at zero), settled, and stable (a pose where the closing hand never
  touches the object is neither converged nor failed);
- the mean number of contacts and how many poses have a tip touching two walls of a
  concave corner (T9, T10).

A failed solve that has not moved away is listed by object and pose. The numba compile
time is measured apart, on a first call, before the clock starts.

    python benchmarks/fractal.py [--depths 1 2 3 4] [--objects T1 ... T10]
"""
from __future__ import annotations

import argparse
import time

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--depths", type=int, nargs="+", default=[1, 2, 3, 4])
    ap.add_argument("--objects", nargs="+", default=[f"T{i}" for i in range(1, 11)])
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    from handopt.families.fractal.design import FractalSpec
    from handopt.families.fractal.evaluate import grasp_test_poses
    from handopt.families.fractal.grasp import SETTLE_BOUND, solve_grasp
    from handopt.objects import builtin

    solve_grasp(FractalSpec.from_params(n=2), builtin("T9"), (0.0, 0.0, 0.3))
    print(f"import and first solve (numba compile or cache load): {time.perf_counter() - t0:.2f} s")
    print(f"objects: {' '.join(args.objects)}; default design, default test poses\n")
    head = ("depth", "s/pair", "slowest", "poses", "converged", "moved", "failed", "settled", "stable",
            "contacts", "corner")
    print("{:>5} {:>7} {:>13} {:>5} {:>9} {:>7} {:>6} {:>7} {:>6} {:>8} {:>6}".format(*head))
    failures = []
    for n in args.depths:
        spec = FractalSpec.from_params(n=n)
        secs, rows = {}, []
        for obj in args.objects:
            shape = builtin(obj)
            t = time.perf_counter()
            for pose in grasp_test_poses(shape):
                r = solve_grasp(spec, shape, pose)
                act = r.delta > 0
                moved = r.displacement >= 0.999 * SETTLE_BOUND * shape.L
                tips = getattr(r, "tips", np.arange(len(r.delta)))[act]  # (before corner contacts: one per tip)
                corner = len(tips) > len(set(tips.tolist()))
                rows.append((r.converged, moved, r.settled, r.stable, r.n_contacts, corner))
                if not r.converged and not moved and r.n_contacts > 0:
                    failures.append((n, obj, tuple(round(float(v), 4) for v in pose), r.iterations, r.displacement))
            secs[obj] = time.perf_counter() - t
        a = np.array(rows, dtype=float)
        conv, ej, settled, stable, nc, corner = a.T
        failed = (conv == 0) & (ej == 0) & (nc > 0)
        slow = max(secs, key=secs.get)
        print(f"{n:>5} {np.mean(list(secs.values())):>7.2f} {slow:>5} {secs[slow]:>6.2f} s {len(a):>5} "
              f"{conv.mean():>9.1%} {ej.mean():>7.1%} {failed.mean():>6.1%} {settled.mean():>7.1%} "
              f"{stable.mean():>6.1%} {nc.mean():>8.2f} {int(corner.sum()):>6}")
    # a miss (the closing hand never touches: no contact, not converged) is neither
    print("\nfailed solves (not converged, not moved away, touching):", "none" if not failures else "")
    for f in failures:
        print(f"  depth {f[0]} {f[1]} pose {f[2]}: {f[3]} iterations, displacement {f[4] * 1e3:.2f} mm")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
