"""Speed and solver outcomes of the Fractal Hand family (docs/model.md §7), by tree depth.

For each depth, solves the default design's grasp at every default test pose of the ten
built-in objects (three offsets × one symmetry period in 15° steps) and prints:

- seconds per (design, object) pair, mean and the slowest object;
- the share of test poses by outcome (``GraspResult.status``): settled; drained (held in
  place, but the preload fell below 10 % of F_a, or could no longer reach it); ejected
  (the object moved SETTLE_BOUND·L from the test pose, where the solve stops by design);
  missed (the straight closing hand never touches the object); max_iter and stalled (a
  stage stopped short of convergence: numbers to keep at zero); failed (an exception);
- the share of stable poses, the mean number of contacts, how many poses have a tip
  touching two walls of a concave corner (T9, T10), and the retained preload (N) of the
  poses held in place (settled or drained): its median and 90th percentile.

With ``--reference`` each object's poses are solved again by the Python reference solver
(``solve_grasp(..., reference=True)``: the Newton iteration in Python over the potential
composed from its kernels; both call the same compiled eigen-decomposition and
trust-region step), and the table gains its seconds per pair, the ratio and how closely
the two agree (same status and iteration count everywhere, the largest |Δq| and |ΔΘ|).

Every pose whose solve stopped short of convergence for another reason than the object
leaving or its preload draining is listed with its reason. The numba compile time is
measured apart, on first calls before the clock starts: with ``--cold`` numba's cache
is pointed at an empty directory, so that is the full compile; otherwise it is mostly a
cache load.

    python benchmarks/fractal.py [--depths 1 2 3 4] [--objects T1 ... T10] [--cold] [--reference]
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

STATUS_COLUMNS = ("settled", "drained", "ejected", "missed", "max_iter", "stalled", "failed")


def _warm_up():
    """First calls of every compiled entry point a solve uses (convex, circular, concave)."""
    from handopt.families.fractal.design import FractalSpec
    from handopt.families.fractal.grasp import solve_grasp
    from handopt.families.fractal.kernels.potential import objective
    from handopt.families.fractal.potential import hand_arrays, shape_arrays
    from handopt.objects import builtin

    spec = FractalSpec.from_params(n=2)
    for obj in ("T1", "T3", "T9"):
        shape = builtin(obj)
        solve_grasp(spec, shape, (0.0, 0.0, 0.3))
        # the L-BFGS-B fallback calls the objective from Python: its own entry point
        u0 = np.zeros(10)
        for order in (1, 2):
            objective(order, np.zeros(7), u0, np.arange(3, 10), np.ones(7), hand_arrays(spec), shape_arrays(shape))


def _agreement(fast, ref):
    """(same status and iterations everywhere, max |Δq| (m or rad), max |ΔΘ|) of two lists
    of grasp results (None where a solve raised)."""
    same, dq, dth = True, 0.0, 0.0
    for a, b in zip(fast, ref):
        if a is None or b is None:
            same &= a is None and b is None
            continue
        same &= a.status == b.status and a.iterations == b.iterations
        dq = max(dq, float(np.max(np.abs(np.asarray(a.q) - np.asarray(b.q)))))
        dth = max(dth, float(np.max(np.abs(np.asarray(a.Theta) - np.asarray(b.Theta)))))
    return same, dq, dth


def _solve_all(spec, shape, poses, reference=False):
    """(results, exceptions): one grasp per pose, None where the solve raised."""
    from handopt.families.fractal.grasp import solve_grasp

    out, errs = [], []
    for pose in poses:
        try:
            out.append(solve_grasp(spec, shape, pose, reference=reference))
            errs.append(None)
        except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
            out.append(None)
            errs.append(type(exc).__name__)
    return out, errs


def _depth_row(n, objects, reference=False):
    """Solve every test pose of ``objects`` at depth n; (row dict, unconverged list).
    With ``reference``, solve them with the Python reference as well and compare."""
    from handopt.families.fractal.design import FractalSpec
    from handopt.families.fractal.evaluate import grasp_test_poses
    from handopt.objects import builtin

    spec = FractalSpec.from_params(n=n)
    secs, status, stable, contacts, corner, held = {}, [], [], [], 0, []
    ref_secs, same, dq, dth = {}, True, 0.0, 0.0
    odd = []
    for obj in objects:
        shape = builtin(obj)
        poses = grasp_test_poses(shape)
        t = time.perf_counter()
        results, errs = _solve_all(spec, shape, poses)
        secs[obj] = time.perf_counter() - t
        if reference:
            t = time.perf_counter()
            ref, _ = _solve_all(spec, shape, poses, reference=True)
            ref_secs[obj] = time.perf_counter() - t
            s_, q_, th_ = _agreement(results, ref)
            same, dq, dth = same and s_, max(dq, q_), max(dth, th_)
        for pose, r, err in zip(poses, results, errs):
            if r is None:
                status.append("failed")
                odd.append((n, obj, pose, "failed", 0, float("nan"), err))
                stable.append(False)
                contacts.append(0)
                continue
            status.append(r.status)
            stable.append(r.stable)
            contacts.append(r.n_contacts)
            tips = r.tips[r.delta > 0]
            corner += int(len(tips) > len(set(tips.tolist())))
            if r.status in ("settled", "drained"):
                held.append(r.preload)
            if r.status in ("max_iter", "stalled"):
                odd.append((n, obj, pose, r.status, r.iterations, r.displacement, ""))
    st = np.array(status)
    slow = max(secs, key=secs.get)
    row = {"depth": n, "s/pair": np.mean(list(secs.values())), "slowest": f"{slow} {secs[slow]:.2f} s",
           "poses": len(st)}
    row.update({k: float(np.mean(st == k)) for k in STATUS_COLUMNS})
    held = np.array(held) if held else np.zeros(1)
    row.update(stable=float(np.mean(stable)), contacts=float(np.mean(contacts)), corner=corner,
               preload_p50=float(np.median(held)), preload_p90=float(np.quantile(held, 0.9)))
    if reference:
        row.update(ref_s=float(np.mean(list(ref_secs.values()))), same=same, dq=dq, dth=dth)
        row["ratio"] = row["ref_s"] / row["s/pair"]
    return row, odd


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--depths", type=int, nargs="+", default=[1, 2, 3, 4])
    ap.add_argument("--objects", nargs="+", default=[f"T{i}" for i in range(1, 11)])
    ap.add_argument("--cold", action="store_true", help="compile into an empty numba cache (full compile time)")
    ap.add_argument("--reference", action="store_true",
                    help="also solve with the Python reference solver: its s/pair, the ratio, the agreement")
    args = ap.parse_args(argv)
    if args.cold:
        os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="handopt-numba-")

    t0 = time.perf_counter()
    _warm_up()
    what = "numba compile, empty cache" if args.cold else "numba compile or cache load"
    print(f"import and first solves ({what}): {time.perf_counter() - t0:.2f} s")
    print(f"objects: {' '.join(args.objects)}; default design, default test poses\n")
    head = ("depth", "s/pair", "slowest", "poses") + STATUS_COLUMNS + ("stable", "contacts", "corner",
                                                                       "preload p50", "p90")
    fmt = "{:>5} {:>7} {:>13} {:>5}" + " {:>8}" * len(STATUS_COLUMNS) + " {:>6} {:>8} {:>6} {:>11} {:>6}"
    print(fmt.format(*head))
    unconverged, compared = [], []
    for n in args.depths:
        row, odd = _depth_row(n, args.objects, args.reference)
        compared.append(row)
        unconverged += odd
        shares = [f"{row[k]:.1%}" for k in STATUS_COLUMNS]
        print(fmt.format(n, f"{row['s/pair']:.3f}", row["slowest"], row["poses"], *shares, f"{row['stable']:.1%}",
                         f"{row['contacts']:.2f}", row["corner"], f"{row['preload_p50']:.3g}",
                         f"{row['preload_p90']:.3g}"))
    if args.reference:
        print("\nagainst the Python reference solver (the same test poses):")
        print(f"{'depth':>5} {'s/pair':>8} {'reference':>10} {'ratio':>6} {'same steps':>10} {'max |dq|':>9} "
              f"{'max |dTheta|':>12}")
        for row in compared:
            print(f"{row['depth']:>5} {row['s/pair']:>8.3f} {row['ref_s']:>10.3f} {row['ratio']:>6.1f} "
                  f"{'yes' if row['same'] else 'NO':>10} {row['dq']:>9.1e} {row['dth']:>12.1e}")
    print("\nstopped short of convergence (not ejected, not drained):", "none" if not unconverged else "")
    if unconverged:
        print(f"  {'depth':>5} {'object':>6} {'pose (x, y, θ)':>26} {'reason':>9} {'iterations':>10} "
              f"{'moved mm':>8} note")
    for n, obj, pose, reason, its, disp, note in unconverged:
        p = "(" + ", ".join(f"{float(v):.4f}" for v in pose) + ")"
        print(f"  {n:>5} {obj:>6} {p:>26} {reason:>9} {its:>10} {disp * 1e3:>8.2f} {note}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
